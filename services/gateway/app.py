"""The HTTP gateway (FastAPI). No torch, no open3d: it validates, stores inputs as artifacts, creates the job
and hands it to the pipeline (Celery by task name when ``GROW2_BROKER_URL`` is set, else the in-process
executor), then serves jobs, progress events, artifacts and batches.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import io
import json
import tarfile
import time
import uuid
import zipfile
from collections import defaultdict
from concurrent.futures import ThreadPoolExecutor
from pathlib import PurePosixPath
from threading import Lock
from typing import Any

from fastapi import Depends, FastAPI, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, PlainTextResponse, StreamingResponse
from pydantic import ValidationError

from services import __version__
from services.common.artifacts import ArtifactNotFoundError, ArtifactStore
from services.common.camera import Intrinsics
from services.common.errors import InvalidInputError
from services.common.images import png_bytes
from services.common.jobs import FINAL, MemoryJobStore, RedisJobStore
from services.common.schemas import (
    SCENE_TASKS,
    BatchItem,
    BatchOut,
    BatchRequest,
    ErrorOut,
    EventOut,
    GroundFields,
    GroundRequest,
    Health,
    JobOut,
    Readiness,
)
from services.common.settings import Settings, get_settings
from services.gateway import inputs
from services.pipeline.graph import QUEUES

ERRORS = {
    401: {"model": ErrorOut, "description": "missing or wrong API key"},
    413: {"model": ErrorOut, "description": "request body too large"},
    422: {"model": ErrorOut, "description": "invalid request (the message names the field)"},
    429: {"model": ErrorOut, "description": "rate limit (Retry-After)"},
    501: {"model": ErrorOut, "description": "needs backends this server does not have configured"},
    503: {"model": ErrorOut, "description": "queue full or broker unavailable (Retry-After)"},
}
GROUND_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": {"$ref": "#/components/schemas/GroundRequest"}},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["rgb", "depth", "intrinsics", "instruction"],
                    "properties": {
                        "rgb": {"type": "string", "format": "binary", "description": "PNG or JPEG"},
                        "depth": {
                            "type": "string",
                            "format": "binary",
                            "description": "16-bit PNG mm or .npy m",
                        },
                        "intrinsics": {
                            "type": "string",
                            "description": "JSON {fx, fy, cx, cy, width, height}",
                        },
                        "instruction": {"type": "string"},
                        "T_world_camera": {"type": "string", "description": "JSON 4×4, row-major"},
                        "task_type": {"type": "string"},
                        "options": {"type": "string", "description": "JSON GroundOptions"},
                    },
                }
            },
        },
    }
}


class _Requests:
    """Per-process request counters by route template and status (Prometheus)."""

    def __init__(self) -> None:
        self.lock = Lock()
        self.n: dict[tuple[str, str, int], int] = defaultdict(int)

    def add(self, method: str, route: str, status: int) -> None:
        with self.lock:
            self.n[(method, route, status)] += 1


class BodyLimit:
    """ASGI middleware: 413 for bodies over ``limit`` bytes (declared or streamed)."""

    def __init__(self, app: Any, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        declared = headers.get(b"content-length")
        too_big = JSONResponse({"detail": f"request body exceeds {self.limit} bytes"}, status_code=413)
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            return await too_big(scope, receive, send)
        seen, over = 0, False

        async def limited() -> dict:
            nonlocal seen, over
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.limit:
                    over = True
                    raise _TooBigError
            return msg

        try:
            await self.app(scope, limited, send)
        except Exception:  # also the ExceptionGroup that other middleware wraps it in
            if not over:
                raise
            await too_big(scope, receive, send)


class _TooBigError(Exception):
    pass


def _job_out(job: dict) -> JobOut:
    return JobOut(**{k: job.get(k) for k in JobOut.model_fields})


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    celery_mode = settings.broker_url is not None
    artifacts = ArtifactStore(settings.artifacts_dir)
    store: RedisJobStore | MemoryJobStore
    if celery_mode:
        from services.common.celery_app import make_celery

        store = RedisJobStore(settings.broker_url, settings.job_ttl)
        celery = make_celery(settings)
        pool = None
    else:
        store = MemoryJobStore()
        celery = None
        pool = ThreadPoolExecutor(settings.embedded_workers, thread_name_prefix="grow2-job")
    counters = _Requests()

    app = FastAPI(
        title="GROW² affordance grounding",
        version=__version__,
        description="Which object to use as the tool, where to grasp and act (3D regions), and how (key poses, "
        "grasps, a Franka Panda trajectory). Frames: camera = OpenCV, metres; world = T_world_camera's frame.",
    )
    app.state.settings, app.state.store, app.state.artifacts = settings, store, artifacts

    @app.middleware("http")
    async def count(request: Request, call_next):
        response = await call_next(request)
        route = request.scope.get("route")
        counters.add(request.method, getattr(route, "path", "unmatched"), response.status_code)
        return response

    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        detail = [
            {"loc": list(e.get("loc", [])), "msg": e.get("msg", ""), "type": e.get("type", "")}
            for e in exc.errors()
        ]
        return JSONResponse({"detail": detail}, status_code=422)

    # ------------------------------------------------------------------------------------------ security
    def api_key(request: Request) -> str:
        keys = settings.keys
        if not keys:
            return "anonymous"
        auth = request.headers.get("authorization", "")
        token = auth[7:].strip() if auth.lower().startswith("bearer ") else ""
        if token not in keys:
            raise HTTPException(401, "missing or invalid API key", headers={"WWW-Authenticate": "Bearer"})
        return hashlib.sha256(token.encode()).hexdigest()[:16]

    def admit(key: str, n: int = 1) -> None:
        try:
            wait = None
            for _ in range(n):
                wait = store.hit_rate_limit(key, settings.rate_limit_per_minute) or wait
            if wait is not None:
                raise HTTPException(
                    429,
                    f"rate limit of {settings.rate_limit_per_minute} jobs/min",
                    {"Retry-After": str(int(wait) + 1)},
                )
            if store.active_count() + n > settings.max_active_jobs:
                raise HTTPException(
                    503, f"queue full ({settings.max_active_jobs} active jobs)", headers={"Retry-After": "5"}
                )
        except HTTPException:
            raise
        except Exception as exc:
            raise HTTPException(503, f"job store unavailable: {exc}", headers={"Retry-After": "5"}) from None

    # ------------------------------------------------------------------------------------------ requests
    def normalise(req: GroundRequest) -> dict:
        """Validated request → the job's record (images become artifacts). Raises HTTPException 4xx/501."""
        rec = req.record()
        if req.scene is not None:
            if req.scene.task not in SCENE_TASKS:
                raise HTTPException(
                    422, f"scene.task: unknown task {req.scene.task!r} (one of {', '.join(SCENE_TASKS)})"
                )
            return rec
        obs = req.observation
        try:
            rgb = inputs.decode_rgb(inputs.b64("observation.rgb", obs.rgb), settings.max_pixels)
            depth = inputs.decode_depth(inputs.b64("observation.depth", obs.depth), settings.max_pixels)
            pose = inputs.check_observation(rgb, depth, obs.intrinsics, obs.T_world_camera)
        except InvalidInputError as exc:
            raise HTTPException(422, f"observation.{exc}") from None
        return store_observation(rec, rgb, depth, obs.intrinsics.model_dump(), pose)

    def store_observation(rec: dict, rgb, depth, intrinsics: dict, pose) -> dict:
        """Check the backends can serve images, store them as artifacts and add them to the record."""
        from services.reasoner.config import ReasonerSettings
        from services.segmenter.config import SegmenterSettings

        if rec["options"].get("reconstructor") == "oracle":
            raise HTTPException(422, "options.reconstructor: oracle needs a scene-kit scene")
        missing = []
        if not ReasonerSettings().is_vlm:
            missing.append("a VLM (REASONER_BACKEND=openai or qwen3vl) to name objects")
        if SegmenterSettings().backend == "oracle":
            missing.append("SAM3 (SEGMENTER_BACKEND=sam3) to segment them")
        if missing:
            raise HTTPException(
                501,
                "this server grounds scene-kit scenes only; images need "
                + " and ".join(missing)
                + " (README, 'Real models on a GPU server')",
            )
        rec["observation"] = {
            "arrays": artifacts.put_arrays(rgb=rgb, depth=depth),
            "rgb_png": artifacts.put(png_bytes(rgb), "image/png"),
            "intrinsics": intrinsics,
            "T_world_camera": None if pose is None else pose.tolist(),
        }
        return rec

    async def parse_ground(request: Request) -> dict:
        """JSON (base64 images) or multipart (files rgb/depth + fields) → the job's record."""
        ctype = request.headers.get("content-type", "")
        if ctype.startswith("multipart/form-data"):
            return await run_in_threadpool(multipart, await request.form())
        try:
            body = await request.json()
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise HTTPException(422, "body: not valid JSON (or send multipart/form-data)") from None
        try:
            req = GroundRequest.model_validate(body)
        except ValidationError as exc:
            raise HTTPException(422, _errors(exc)) from None
        return await run_in_threadpool(normalise, req)

    def multipart(form) -> dict:
        """Files ``rgb``, ``depth`` and text fields → the job's record."""
        try:
            intr = Intrinsics(**(_form_json(form, "intrinsics", True) or {}))
            fields = GroundFields(
                instruction=_form_text(form, "instruction", True),
                task_type=_form_text(form, "task_type"),
                options=_form_json(form, "options") or {},
            )
        except (ValidationError, TypeError) as exc:
            raise HTTPException(422, _errors(exc) if isinstance(exc, ValidationError) else str(exc)) from None
        try:
            rgb = inputs.decode_rgb(_form_file(form, "rgb"), settings.max_pixels)
            depth = inputs.decode_depth(_form_file(form, "depth"), settings.max_pixels)
            pose = inputs.check_observation(rgb, depth, intr, _form_json(form, "T_world_camera"))
        except InvalidInputError as exc:
            raise HTTPException(422, str(exc)) from None
        return store_observation(fields.record(), rgb, depth, intr.model_dump(), pose)

    def start(record: dict, key: str, batch: str | None = None) -> str:
        job_id = uuid.uuid4().hex
        meta = {"key": key} if batch is None else {"key": key, "batch": batch}
        try:
            store.create(job_id, record, meta)
            if celery is not None:
                from services.pipeline.celery_exec import submit

                submit(celery, store, job_id)
            else:
                from services.pipeline.runner import context_for, run_inline

                pool.submit(run_inline, context_for(settings), store, job_id)
        except HTTPException:
            raise
        except Exception as exc:
            with contextlib.suppress(Exception):  # the store may be what is down
                store.finish(job_id, "failed", error=f"could not be queued: {exc}")
            raise HTTPException(503, f"broker unavailable: {exc}", headers={"Retry-After": "5"}) from None
        return job_id

    def get_job(job_id: str) -> dict:
        job = store.get(job_id) if len(job_id) <= 64 else None
        if job is None:
            raise HTTPException(404, f"no job {job_id!r}")
        if job["status"] not in FINAL and time.time() - job["updated"] > settings.stall_after:
            store.finish(
                job_id, "failed", error=f"no progress for {settings.stall_after:.0f} s (a lost worker?)"
            )
            job = store.get(job_id)
        return job

    async def wait_final(job_id: str, wait: float) -> dict:
        # Woken by the job's final write (no polling); re-read at least every 2 s so a stalled job is
        # failed by get_job rather than waited on.
        deadline = time.monotonic() + wait
        while True:
            job = get_job(job_id)
            left = deadline - time.monotonic()
            if job["status"] in FINAL or left <= 0:
                return job
            try:
                await store.await_final(job_id, min(left, 2.0))
            except Exception:  # the store is down or restarting: back off, and let get_job report it
                await asyncio.sleep(min(left, 0.1))

    def location(job_id: str) -> dict:
        return {"Location": f"/v1/jobs/{job_id}"}

    # ------------------------------------------------------------------------------------------ routes
    @app.get("/healthz", response_model=Health, tags=["operations"])
    def healthz() -> Health:
        """Liveness (the process answers)."""
        return Health()

    @app.get("/readyz", response_model=Readiness, tags=["operations"], responses={503: {"model": Readiness}})
    def readyz():
        """Readiness: the broker answers and every queue has a live worker (Celery mode)."""
        if not celery_mode:
            return Readiness(ready=True, mode="embedded", detail="stages run in-process")
        ok = store.ping()
        workers = store.workers() if ok else {}
        counts = {q: len(workers.get(q, [])) for q in QUEUES}
        models = {
            q: str(w[0].get("models", {}).get(q, ""))
            for q, w in workers.items()
            if w and w[0].get("models", {}).get(q)
        }
        missing = [q for q, n in counts.items() if n == 0]
        ready = ok and not missing
        detail = "" if ready else ("broker unreachable" if not ok else f"no worker on {', '.join(missing)}")
        body = Readiness(ready=ready, mode="celery", broker=ok, workers=counts, models=models, detail=detail)
        return body if ready else JSONResponse(body.model_dump(), status_code=503)

    @app.get("/metrics", response_class=PlainTextResponse, tags=["operations"])
    def metrics() -> str:
        """Prometheus text: requests, stage latencies, job outcomes, active jobs, queue depths."""
        lines = ["# TYPE grow2_requests_total counter"]
        with counters.lock:
            for (m, r, s), n in sorted(counters.n.items()):
                lines.append(f'grow2_requests_total{{method="{m}",route="{r}",status="{s}"}} {n}')
        try:
            m = store.metrics()
        except Exception:
            m = {"stage_sum": {}, "stage_count": {}, "outcomes": {}, "active": 0}
        lines.append("# TYPE grow2_stage_seconds summary")
        for k in sorted(m["stage_sum"]):
            lines.append(f'grow2_stage_seconds_sum{{stage="{k}"}} {m["stage_sum"][k]:.6f}')
            lines.append(f'grow2_stage_seconds_count{{stage="{k}"}} {m["stage_count"].get(k, 0)}')
        lines.append("# TYPE grow2_jobs_total counter")
        lines += [f'grow2_jobs_total{{status="{k}"}} {v}' for k, v in sorted(m["outcomes"].items())]
        lines += ["# TYPE grow2_active_jobs gauge", f"grow2_active_jobs {m['active']}"]
        if celery_mode:
            try:
                depths = store.queue_depths(list(QUEUES))
                lines.append("# TYPE grow2_queue_depth gauge")
                lines += [f'grow2_queue_depth{{queue="{q}"}} {n}' for q, n in depths.items()]
            except Exception:
                pass
        return "\n".join(lines) + "\n"

    @app.post(
        "/v1/ground",
        response_model=JobOut,
        tags=["grounding"],
        openapi_extra=GROUND_BODY,
        responses={202: {"model": JobOut, "description": "still running: poll Location"}, **ERRORS},
    )
    async def ground(
        request: Request,
        wait: float = Query(
            None, ge=0, le=600, description="seconds to wait for the result (default: server's)"
        ),
        key: str = Depends(api_key),
    ):
        """Ground an instruction and wait for the result; 202 with the job (and Location) if it takes longer."""
        record = await parse_ground(request)
        admit(key)
        job_id = start(record, key)
        job = await wait_final(job_id, settings.default_wait if wait is None else wait)
        out = _job_out(job).model_dump(mode="json")
        return JSONResponse(out, status_code=200 if job["status"] in FINAL else 202, headers=location(job_id))

    @app.post(
        "/v1/jobs",
        response_model=JobOut,
        status_code=202,
        tags=["jobs"],
        openapi_extra=GROUND_BODY,
        responses=ERRORS,
    )
    async def submit_job(request: Request, key: str = Depends(api_key)):
        """Submit a grounding job; returns at once (202, Location)."""
        record = await parse_ground(request)
        admit(key)
        job_id = start(record, key)
        return JSONResponse(
            _job_out(get_job(job_id)).model_dump(mode="json"), status_code=202, headers=location(job_id)
        )

    @app.get(
        "/v1/jobs/{job_id}",
        response_model=JobOut,
        tags=["jobs"],
        responses={404: {"model": ErrorOut}, 401: ERRORS[401]},
    )
    def job_status(job_id: str, key: str = Depends(api_key)) -> JobOut:
        """Status, current stage, error or result."""
        return _job_out(get_job(job_id))

    @app.delete(
        "/v1/jobs/{job_id}",
        response_model=JobOut,
        tags=["jobs"],
        responses={404: {"model": ErrorOut}, 401: ERRORS[401]},
    )
    def cancel(job_id: str, key: str = Depends(api_key)) -> JobOut:
        """Cancel a job (no effect on one that has ended); a running stage finishes, nothing after it runs."""
        get_job(job_id)
        store.finish(job_id, "cancelled", error="cancelled by the client")
        return _job_out(get_job(job_id))

    @app.get(
        "/v1/jobs/{job_id}/events",
        tags=["jobs"],
        responses={
            200: {"content": {"text/event-stream": {}}, "description": "SSE; data = EventOut JSON"},
            404: {"model": ErrorOut},
        },
    )
    async def events(
        job_id: str,
        request: Request,
        after: int = Query(0, ge=0, le=10**6, description="resume after this event id (or Last-Event-ID)"),
        key: str = Depends(api_key),
    ):
        """Server-sent events: one per stage start/end (with seconds) and the job's status changes; the stream
        ends after the final status."""
        get_job(job_id)
        last = request.headers.get("last-event-id")
        start_at = int(last) if last and last.isdigit() else after

        async def stream():
            seq, idle = start_at, 0.0
            while True:
                evs = await run_in_threadpool(store.events, job_id, seq)
                for e in evs:
                    seq = e["seq"]
                    yield f"id: {seq}\nevent: {e['type']}\ndata: {EventOut(**e).model_dump_json(exclude_none=True)}\n\n"
                    if e["type"] == "job" and e.get("status") in FINAL:
                        return
                job = store.get(job_id)
                if job is None or (job["status"] in FINAL and not evs):
                    return
                if await request.is_disconnected():
                    return
                idle = 0.0 if evs else idle + 0.05
                if idle >= 15:
                    idle = 0.0
                    yield ": keep-alive\n\n"
                await asyncio.sleep(0.05)

        return StreamingResponse(
            stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
        )

    @app.get(
        "/v1/artifacts/{artifact_id}",
        tags=["artifacts"],
        responses={200: {"content": {"application/octet-stream": {}}}, 404: {"model": ErrorOut}},
    )
    def artifact(artifact_id: str, key: str = Depends(api_key)):
        """An artifact by id: meshes (PLY, GLB), region point clouds (PLY) and arrays (.npz), images (PNG)."""
        try:
            path = artifacts.path(artifact_id)
            media = path.with_suffix(".type").read_text() if path.with_suffix(".type").exists() else None
        except (ArtifactNotFoundError, InvalidInputError):
            raise HTTPException(404, f"no artifact {artifact_id!r}") from None
        ext = {
            "application/x-ply": "ply",
            "model/gltf-binary": "glb",
            "image/png": "png",
            "application/x-npz": "npz",
        }
        name = f"{artifact_id[:16]}.{ext.get(media or '', 'bin')}"
        return FileResponse(path, media_type=media or "application/octet-stream", filename=name)

    def batch_out(batch_id: str) -> BatchOut:
        rec = store.get_batch(batch_id) if len(batch_id) <= 64 else None
        if rec is None:
            raise HTTPException(404, f"no batch {batch_id!r}")
        items, counts = [], defaultdict(int)
        n = len(rec["jobs"]) + len(rec["errors"])
        jobs = iter(rec["jobs"])
        for i in range(n):
            if i in rec["errors"]:
                items.append(BatchItem(index=i, job_id=None, status="rejected", error=rec["errors"][i]))
            else:
                jid = next(jobs)
                j = store.get(jid) or {"status": "failed", "error": "job record expired"}
                items.append(BatchItem(index=i, job_id=jid, status=j["status"], error=j.get("error")))
            counts[items[-1].status] += 1
        return BatchOut(id=batch_id, counts=dict(counts), items=items)

    def create_batch(records: list[dict | str], key: str) -> BatchOut:
        """``records``: a job record, or a string saying why that item was rejected."""
        admit(key, sum(isinstance(r, dict) for r in records))
        batch_id = uuid.uuid4().hex
        ids, errors = [], {}
        for i, r in enumerate(records):
            if isinstance(r, str):
                errors[i] = r
            else:
                ids.append(start(r, key, batch_id))
        store.create_batch(batch_id, ids, errors)
        return batch_out(batch_id)

    @app.post("/v1/batches", response_model=BatchOut, status_code=202, tags=["batches"], responses=ERRORS)
    async def batch(req: BatchRequest, key: str = Depends(api_key)):
        """Many requests at once; an item that fails validation is reported per item, the others run."""
        if len(req.requests) > settings.max_batch:
            raise HTTPException(422, f"requests: at most {settings.max_batch} per batch")

        def norm(r: GroundRequest) -> dict | str:
            try:
                return normalise(r)
            except HTTPException as exc:
                return f"{exc.status_code}: {exc.detail}"

        records = [await run_in_threadpool(norm, r) for r in req.requests]
        return _accepted(await run_in_threadpool(create_batch, records, key))

    @app.post(
        "/v1/batches/archive",
        response_model=BatchOut,
        status_code=202,
        tags=["batches"],
        responses=ERRORS,
        openapi_extra={
            "requestBody": {
                "required": True,
                "content": {
                    "multipart/form-data": {
                        "schema": {
                            "type": "object",
                            "required": ["archive"],
                            "properties": {
                                "archive": {
                                    "type": "string",
                                    "format": "binary",
                                    "description": ".tar, .tar.gz or .zip",
                                },
                                "options": {
                                    "type": "string",
                                    "description": "JSON GroundOptions for every item",
                                },
                            },
                        }
                    }
                },
            }
        },
    )
    async def batch_archive(request: Request, key: str = Depends(api_key)):
        """An archive of scene-kit scene folders (each with scene.json); one job per folder."""
        form = await request.form()
        data = _form_file(form, "archive")
        try:
            base = GroundFields(options=_form_json(form, "options") or {}).record()
        except (ValidationError, TypeError) as exc:
            raise HTTPException(422, f"options: {exc}") from None
        folders = await run_in_threadpool(_scene_folders, data, settings.max_batch)
        records: list[dict | str] = [
            {**base, "scene": {"archive": artifacts.put(tar_bytes, "application/x-tar"), "folder": name}}
            for name, tar_bytes in folders
        ]
        return _accepted(await run_in_threadpool(create_batch, records, key))

    @app.get(
        "/v1/batches/{batch_id}",
        response_model=BatchOut,
        tags=["batches"],
        responses={404: {"model": ErrorOut}},
    )
    def batch_status(batch_id: str, key: str = Depends(api_key)) -> BatchOut:
        """Counts by status and each item's job id, status and error."""
        return batch_out(batch_id)

    return app


def _accepted(batch: BatchOut) -> JSONResponse:
    return JSONResponse(
        batch.model_dump(mode="json"), status_code=202, headers={"Location": f"/v1/batches/{batch.id}"}
    )


def _form_text(form, name: str, required: bool = False) -> str | None:
    v = form.get(name)
    if v is None or (isinstance(v, str) and not v.strip()):
        if required:
            raise HTTPException(422, f"{name}: required")
        return None
    if not isinstance(v, str):
        raise HTTPException(422, f"{name}: must be a text field")
    return v


def _form_json(form, name: str, required: bool = False) -> Any:
    v = _form_text(form, name, required)
    if v is None:
        return None
    try:
        return json.loads(v)
    except json.JSONDecodeError:
        raise HTTPException(422, f"{name}: not valid JSON") from None


def _form_file(form, name: str) -> bytes:
    f = form.get(name)
    if f is None or isinstance(f, str):
        raise HTTPException(422, f"{name}: required file")
    return f.file.read()


def _errors(exc: ValidationError) -> str:
    return "; ".join(f"{'.'.join(str(p) for p in e['loc']) or 'body'}: {e['msg']}" for e in exc.errors())


def _scene_folders(data: bytes, limit: int, max_member: int = 256 * 2**20) -> list[tuple[str, bytes]]:
    """Archive bytes → [(folder name, that folder re-packed as a plain tar)], one per folder with a
    scene.json. Refuses links, absolute or parent paths, and more than ``limit`` folders."""
    members: dict[str, bytes] = {}
    try:
        if data[:4] == b"PK\x03\x04":
            with zipfile.ZipFile(io.BytesIO(data)) as z:
                for info in z.infolist():
                    if info.is_dir():
                        continue
                    if info.file_size > max_member:
                        raise HTTPException(422, f"archive: {info.filename} is too large")
                    members[info.filename] = z.read(info)
        else:
            with tarfile.open(fileobj=io.BytesIO(data), mode="r:*") as t:
                for m in t.getmembers():
                    if m.isdir():
                        continue
                    if not m.isfile():
                        raise HTTPException(422, f"archive: {m.name} is a link or device, not a file")
                    if m.size > max_member:
                        raise HTTPException(422, f"archive: {m.name} is too large")
                    members[m.name] = t.extractfile(m).read()
    except (tarfile.TarError, zipfile.BadZipFile, EOFError, OSError):
        raise HTTPException(422, "archive: not a readable .tar, .tar.gz or .zip") from None
    for name in members:
        p = PurePosixPath(name)
        if p.is_absolute() or ".." in p.parts or "\\" in name:
            raise HTTPException(422, f"archive: unsafe member path {name!r}")
    roots = sorted(str(PurePosixPath(n).parent) for n in members if PurePosixPath(n).name == "scene.json")
    if not roots:
        raise HTTPException(422, "archive: no scene folder (a folder with scene.json) inside")
    if len(roots) > limit:
        raise HTTPException(422, f"archive: {len(roots)} scene folders, at most {limit} per batch")
    out = []
    for root in roots:
        prefix = "" if root == "." else root + "/"
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as t:
            for name, content in sorted(members.items()):
                if name.startswith(prefix) and (prefix or "/" not in name.replace("meshes/", "", 1)):
                    info = tarfile.TarInfo(name[len(prefix) :])
                    info.size = len(content)
                    t.addfile(info, io.BytesIO(content))
        out.append((root, buf.getvalue()))
    return out


def __getattr__(name: str):  # `uvicorn services.gateway.app:app` builds the app on first access
    if name == "app":
        return create_app()
    raise AttributeError(name)


def openapi_document() -> dict:
    """The OpenAPI document (embedded settings: the routes and schemas do not depend on the mode)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        return create_app(Settings(broker_url=None, artifacts_dir=tmp)).openapi()
