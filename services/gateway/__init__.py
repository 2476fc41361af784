"""FastAPI gateway (no torch in its own imports; embedded mode pulls the stage code in-process)."""
