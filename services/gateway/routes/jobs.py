"""Jobs: submit, status, cancel, and the server-sent progress events."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, JSONResponse, Response, StreamingResponse

from services.common.artifacts import ArtifactNotFoundError
from services.common.schemas import EventOut, JobOut
from services.common.vocab import FINAL
from services.gateway.deps import ApiKey, GatewayDep
from services.gateway.parsing import parse_ground
from services.gateway.responses import ERRORS, GROUND_BODY, NOT_FOUND
from services.gateway.routes import job_out, job_response, location
from services.gateway.runtime import Gateway, unavailable

router = APIRouter(tags=["jobs"])


@router.post("/v1/jobs", response_model=JobOut, status_code=202, openapi_extra=GROUND_BODY, responses=ERRORS)
async def submit_job(request: Request, gw: GatewayDep, key: ApiKey):
    """Submit a grounding job; returns at once (202, Location)."""
    record = await parse_ground(request, gw)
    gw.admit(key)
    job_id = gw.start(record, key)
    return JSONResponse(
        job_out(gw.get_job(job_id, key)).model_dump(mode="json"), status_code=202, headers=location(job_id)
    )


@router.get("/v1/jobs/{job_id}", response_model=JobOut, responses=NOT_FOUND)
def job_status(job_id: str, gw: GatewayDep, key: ApiKey) -> Response:
    """Status, current stage, error or result (404 for another key's job)."""
    return job_response(gw.get_job(job_id, key, raw_result=True))


@router.delete("/v1/jobs/{job_id}", response_model=JobOut, responses=NOT_FOUND)
def cancel(job_id: str, gw: GatewayDep, key: ApiKey) -> JobOut:
    """Cancel a job (no effect on one that has ended); a running stage finishes, nothing after it runs."""
    gw.get_job(job_id, key)
    try:
        gw.store.finish(job_id, "cancelled", error="cancelled by the client")
    except Exception as exc:
        raise unavailable("job store", exc) from None
    return job_out(gw.get_job(job_id, key))


def _grounded(job: dict, need: str) -> dict:
    """The job if it is a succeeded grounding job (a benchmark episode's result has no scene to show)."""
    result = job.get("result")
    if job["status"] != "succeeded" or not isinstance(result, dict):
        raise HTTPException(409, f"job {job['id']!r} is {job['status']}: {need}")
    if "selection" not in result or "observation" not in result:
        raise HTTPException(409, f"job {job['id']!r} is not a grounding job: {need}")
    return job


# What the routes built from a finished job's artifacts answer besides 200.
_FINISHED_JOB = {
    404: NOT_FOUND[404],
    409: {"description": "the job has not succeeded (yet), or is not a grounding job"},
    410: {"description": "an artifact the job needs was removed by retention"},
}


def _from_artifacts(gw: Gateway, job: dict, make):
    """``make(result, get_bytes, get_arrays)`` on a job's result and the gateway's artifact store; 410 when
    retention removed an artifact it needs."""
    try:
        return make(job["result"], lambda i: gw.artifacts.get(i)[0], gw.artifacts.get_arrays)
    except ArtifactNotFoundError as exc:
        raise HTTPException(
            410, f"an artifact of job {job['id']!r} was removed by retention ({exc})"
        ) from None


@router.get(
    "/v1/jobs/{job_id}/view",
    response_class=HTMLResponse,
    responses={
        200: {"content": {"text/html": {}}, "description": "the self-contained 3D viewer page"},
        **_FINISHED_JOB,
    },
)
async def view(job_id: str, gw: GatewayDep, key: ApiKey) -> HTMLResponse:
    """A self-contained page (no network): tool and target meshes, the table, the three regions, grasp and
    key poses as gripper frames, and the Panda following the planned trajectory (play / pause; orbit, pan,
    zoom). ``#frame=K`` opens it paused at waypoint K, ``#panel=0`` without the legend."""
    from services.pipeline.viewer import viewer_html, viewer_scene

    job = _grounded(gw.get_job(job_id, key), "the viewer shows a succeeded grounding job")

    return HTMLResponse(
        await run_in_threadpool(_from_artifacts, gw, job, lambda *a: viewer_html(viewer_scene(*a)))
    )


@router.get(
    "/v1/jobs/{job_id}/rerun",
    response_class=Response,
    responses={
        200: {"content": {"application/octet-stream": {}}, "description": "a Rerun recording (.rrd)"},
        **_FINISHED_JOB,
        501: {"description": "rerun-sdk is not installed on this gateway (pip install 'grow2[rerun]')"},
    },
)
async def rerun(job_id: str, gw: GatewayDep, key: ApiKey) -> Response:
    """The job as a Rerun recording (open it with ``rerun job.rrd``): camera, images and masks, meshes,
    regions, grasp and key poses, and the Panda along the trajectory on the ``plan_time`` timeline."""
    from services.pipeline import rerun_export

    job = _grounded(gw.get_job(job_id, key), "a recording needs a succeeded grounding job")
    if not rerun_export.available():
        raise HTTPException(501, "this gateway cannot write Rerun recordings: pip install 'grow2[rerun]'")

    data = await run_in_threadpool(_from_artifacts, gw, job, rerun_export.rrd_bytes)
    return Response(
        data,
        media_type="application/octet-stream",
        headers={"Content-Disposition": f'attachment; filename="{job_id}.rrd"'},
    )


@router.get(
    "/v1/jobs/{job_id}/events",
    responses={
        200: {"content": {"text/event-stream": {}}, "description": "SSE; data = EventOut JSON"},
        404: NOT_FOUND[404],
    },
)
async def events(
    job_id: str,
    request: Request,
    gw: GatewayDep,
    key: ApiKey,
    after: int = Query(0, ge=0, le=10**6, description="resume after this event id (or Last-Event-ID)"),
):
    """Server-sent events: one per stage start/end (with seconds) and the job's status changes; the stream
    ends after the final status."""
    gw.get_job(job_id, key)
    return event_stream(gw, request, job_id, after)


def event_stream(gw: Gateway, request: Request, job_id: str, after: int) -> StreamingResponse:
    """The SSE response for a job's (or a benchmark's) events from ``Last-Event-ID`` (bounded) or ``after``."""
    last = request.headers.get("last-event-id")
    start_at = int(last) if last and last.isascii() and last.isdigit() and len(last) <= 7 else after
    return StreamingResponse(
        _stream(gw, request, job_id, start_at),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache"},
    )


async def _stream(gw: Gateway, request: Request, job_id: str, seq: int):
    """SSE frames from event ``seq`` on, a keep-alive comment every 15 s of silence, until the final status."""
    idle = 0.0
    while True:
        evs = await run_in_threadpool(gw.store.events, job_id, seq)
        for e in evs:
            seq = e["seq"]
            data = EventOut(**e).model_dump_json(exclude_none=True)
            yield f"id: {seq}\nevent: {e['type']}\ndata: {data}\n\n"
            if e["type"] == "job" and e.get("status") in FINAL:
                return
        job = await run_in_threadpool(gw.store.get, job_id)  # applies the stall rule
        if job is None or (job["status"] in FINAL and not evs):
            return
        if await request.is_disconnected():
            return
        idle = 0.0 if evs else idle + 0.05
        if idle >= 15:
            idle = 0.0
            yield ": keep-alive\n\n"
        await asyncio.sleep(0.05)
