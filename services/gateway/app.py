"""The HTTP API. This first version runs in embedded mode only (the stage functions in-process, one job at a
time per worker thread); the Celery executor, jobs, events and artifacts come next (issue 6)."""

from __future__ import annotations

import time
from collections import defaultdict
from threading import Lock

from fastapi import FastAPI, HTTPException
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import PlainTextResponse

from services import __version__
from services.common.errors import Grow2Error
from services.common.schemas import GroundRequest, GroundResponse, Health, Readiness


class _Metrics:
    """Prometheus text exposition of request counts, errors and stage latencies (sums and counts)."""

    def __init__(self) -> None:
        self.lock = Lock()
        self.requests: dict[tuple[str, int], int] = defaultdict(int)
        self.stage_sum: dict[str, float] = defaultdict(float)
        self.stage_count: dict[str, int] = defaultdict(int)

    def request(self, route: str, status: int) -> None:
        with self.lock:
            self.requests[(route, status)] += 1

    def stages(self, timings: dict[str, float]) -> None:
        with self.lock:
            for k, v in timings.items():
                self.stage_sum[k] += v
                self.stage_count[k] += 1

    def text(self) -> str:
        with self.lock:
            lines = ["# TYPE grow2_requests_total counter"]
            lines += [
                f'grow2_requests_total{{route="{r}",status="{s}"}} {n}'
                for (r, s), n in sorted(self.requests.items())
            ]
            lines.append("# TYPE grow2_stage_seconds summary")
            for k in sorted(self.stage_sum):
                name = k.replace(" ", "_")
                lines.append(f'grow2_stage_seconds_sum{{stage="{name}"}} {self.stage_sum[k]:.6f}')
                lines.append(f'grow2_stage_seconds_count{{stage="{name}"}} {self.stage_count[k]}')
        return "\n".join(lines) + "\n"


def create_app() -> FastAPI:
    app = FastAPI(
        title="GROW² affordance grounding",
        version=__version__,
        description="Which object to use as the tool, where to grasp and act (3D regions), and how "
        "(key poses, grasps, a Franka Panda trajectory).",
    )
    metrics = _Metrics()

    @app.get("/healthz", response_model=Health, tags=["operations"])
    def healthz() -> Health:
        """Liveness."""
        return Health()

    @app.get("/readyz", response_model=Readiness, tags=["operations"])
    def readyz() -> Readiness:
        """Readiness: embedded mode needs no broker and no workers."""
        return Readiness(ready=True, mode="embedded", detail="stages run in-process; scene-kit scenes only")

    @app.get("/metrics", response_class=PlainTextResponse, tags=["operations"])
    def prometheus() -> str:
        """Prometheus metrics."""
        return metrics.text()

    @app.post(
        "/v1/ground",
        response_model=GroundResponse,
        tags=["grounding"],
        responses={422: {"description": "invalid request"}, 501: {"description": "needs models"}},
    )
    async def ground(req: GroundRequest) -> GroundResponse:
        """Ground an instruction on a scene-kit scene (embedded mode) and return selection, regions and plan."""
        from services.pipeline.embedded import ground_scene
        from services.simulator.scene import sample_scene

        t0 = time.perf_counter()
        if req.images is not None:
            metrics.request("/v1/ground", 501)
            raise HTTPException(
                501,
                "embedded mode grounds scene-kit scenes only: the embedded default has no "
                "model to name and segment objects in arbitrary images; configure VLM and "
                "SAM3 backends (see README, 'Real models')",
            )
        if req.scene is None:
            metrics.request("/v1/ground", 422)
            raise HTTPException(422, "give a scene (task, seed, occlusion)")
        try:
            scene = sample_scene(req.scene.task, req.scene.seed, occlusion=req.scene.occlusion)
            result = await run_in_threadpool(
                ground_scene, scene, req.options.reconstructor, req.options.n_views, req.options.plan
            )
        except Grow2Error as exc:
            metrics.request("/v1/ground", 422)
            raise HTTPException(422, str(exc)) from None
        result.pop("_arrays", None)
        metrics.stages(result["timings"])
        metrics.request("/v1/ground", 200)
        result["timings"]["gateway_total"] = time.perf_counter() - t0
        return GroundResponse(**{k: result.get(k) for k in GroundResponse.model_fields})

    return app


app = create_app()
