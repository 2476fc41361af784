"""What each service's worker loads and can do, from the service's own ``stages`` module: ``warm(ctx) ->
label`` loads its backend; ``capabilities() -> {name: bool}`` says what it serves. Workers report both in
their heartbeats, and the gateway decides from those reports (Celery mode) or from this process's own
services (embedded mode) whether it can serve an uploaded image — never from its own copy of the
services' settings.
"""

from __future__ import annotations

from services.pipeline.graph import resolve

# Queues whose service has a backend to load and capabilities to report.
HOOKS: dict[str, str] = {
    "reasoner": "services.reasoner.stages",
    "segmenter": "services.segmenter.stages",
    "reconstructor": "services.reconstructor.stages",
    "simulator": "services.simulator.stages",
}

# What an uploaded image needs (capability → what to configure), in pipeline order.
IMAGE_NEEDS: dict[str, str] = {
    "name_objects": "a VLM (REASONER_BACKEND=openai or qwen3vl) to name objects",
    "segment_images": "SAM3 (SEGMENTER_BACKEND=sam3) to segment them",
}


def warm(ctx, queues: list[str]) -> dict[str, str]:
    """Load each queue's backend now (not on the first job); returns queue → backend label."""
    return {q: resolve(f"{HOOKS[q]}:warm")(ctx) for q in queues if q in HOOKS}


def capabilities(queues: list[str]) -> dict[str, bool]:
    """The capabilities of the services behind ``queues``, as this process's settings configure them."""
    out: dict[str, bool] = {}
    for q in queues:
        if q in HOOKS:
            out.update(resolve(f"{HOOKS[q]}:capabilities")())
    return out


def merge(reports: list[dict[str, bool]]) -> dict[str, bool]:
    """Capabilities of a fleet: a capability is there when any live worker reports it."""
    out: dict[str, bool] = {}
    for r in reports:
        for k, v in r.items():
            out[k] = out.get(k, False) or bool(v)
    return out


def missing_for_images(caps: dict[str, bool]) -> list[str]:
    """What is missing (in words) to ground an uploaded image with these capabilities."""
    return [need for cap, need in IMAGE_NEEDS.items() if not caps.get(cap)]


def missing_for_benchmark(caps: dict[str, bool], spec: dict) -> tuple[str, str] | None:
    """(field, why) when this fleet cannot run the benchmark ``spec``, else None."""
    if not caps.get("physics"):
        return "methods", "physics episodes need SAPIEN (pip install '.[simulator]') on a simulator worker"
    rec = (spec.get("options") or {}).get("reconstructor")
    pipeline = any(m in ("pipeline", "single-view") for m in spec["methods"])
    if pipeline and rec and not caps.get(f"reconstructor_{rec}"):
        return (
            "reconstructor",
            f"no live reconstructor worker serves {rec!r} (README, 'Real models on a GPU server')",
        )
    return None
