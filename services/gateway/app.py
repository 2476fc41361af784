"""The HTTP gateway (FastAPI app factory). No torch, no open3d: it validates, stores inputs as artifacts,
creates the job and hands it to the pipeline (Celery by task name when ``GROW2_BROKER_URL`` is set, else the
in-process executor), then serves jobs, progress events, artifacts and batches.

Layout: ``runtime.py`` (store, artifacts, executor; admission, start, wait), ``deps.py`` (dependencies),
``parsing.py`` / ``inputs.py`` (requests and images), ``archives.py``, ``middleware.py``, ``responses.py``
(OpenAPI fragments) and one router per resource under ``routes/``.
"""

from __future__ import annotations

import contextlib

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi_offline import FastAPIOffline

from services import __version__
from services.common.settings import Settings, get_settings
from services.gateway.middleware import BodyLimit
from services.gateway.routes import artifacts, batches, benchmarks, ground, jobs, ops
from services.gateway.runtime import Gateway

DESCRIPTION = (
    "Which object to use as the tool, where to grasp and act (3D regions), and how (key poses, "
    "grasps, a Franka Panda trajectory). Frames: camera = the observing camera's OpenCV frame (x right, "
    "y down, z forward); world = base = the robot's base frame (the Panda's base at the origin, z up), in "
    "which T_world_camera is the camera's pose. Metres, radians."
)


def create_app(settings: Settings | None = None) -> FastAPI:
    """The gateway for ``settings`` (default: the environment's)."""
    gw = Gateway(settings or get_settings())
    gw.start_sweeper()
    gw.start_feeder()

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI):
        yield
        gw.close()  # the reaper, the artifact sweeper and the benchmark feeder stop with the app

    # /docs and /redoc from the Swagger UI and ReDoc bundles fastapi-offline ships (no CDN: labs run this
    # on networks without internet), served under /static-offline-docs.
    app = FastAPIOffline(
        title="GROW² affordance grounding", version=__version__, description=DESCRIPTION, lifespan=lifespan
    )
    app.state.gateway = gw
    app.state.settings, app.state.store, app.state.artifacts = gw.settings, gw.store, gw.artifacts

    @app.middleware("http")
    async def count(request: Request, call_next):
        response = await call_next(request)
        route = request.scope.get("route")
        gw.counters.add(request.method, getattr(route, "path", "unmatched"), response.status_code)
        return response

    app.add_middleware(BodyLimit, limit=gw.settings.max_body_bytes)
    app.add_exception_handler(RequestValidationError, _invalid)
    for r in (ops, ground, jobs, artifacts, batches, benchmarks):
        app.include_router(r.router)
    return app


async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
    detail = [
        {"loc": list(e.get("loc", [])), "msg": e.get("msg", ""), "type": e.get("type", "")}
        for e in exc.errors()
    ]
    return JSONResponse({"detail": detail}, status_code=422)


def __getattr__(name: str):  # `uvicorn services.gateway.app:app` builds the app on first access
    if name == "app":
        return create_app()
    raise AttributeError(name)


def openapi_document() -> dict:
    """The OpenAPI document (embedded settings: the routes and schemas do not depend on the mode)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        return create_app(Settings(broker_url=None, artifacts_dir=tmp)).openapi()
