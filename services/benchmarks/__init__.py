"""Benchmarks that run whole jobs (the stage graph, embedded) over scene-kit scenes and score them. A layer
above the pipeline, beside the gateway: ``grow2 bench …`` calls these."""
