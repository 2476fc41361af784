"""Benchmarks: the physics benchmark as a job (``services.pipeline.benchmark``): submit, the table so far,
per-episode progress events, cancel."""

from __future__ import annotations

import uuid

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse

from services.common.schemas import BenchmarkOut, BenchmarkRequest, EpisodeOut
from services.gateway.deps import ApiKey, GatewayDep
from services.gateway.responses import ERRORS, NOT_FOUND
from services.gateway.runtime import Gateway, unavailable

router = APIRouter(tags=["benchmarks"])


def _bench(gw: Gateway, bench_id: str, key: str) -> dict:
    job = gw.get_job(bench_id, key)  # 404 for another key's or a missing one
    try:
        request = gw.store.request(bench_id)
    except KeyError:
        raise HTTPException(404, f"no benchmark {bench_id!r}") from None
    if "benchmark" not in request:
        raise HTTPException(404, f"{bench_id!r} is a job, not a benchmark (GET /v1/jobs/{bench_id})")
    return job | {"request": request["benchmark"]}


def benchmark_out(gw: Gateway, bench_id: str, key: str) -> BenchmarkOut:
    """Status, the table so far and every episode (from the benchmark's stored outputs and the episode
    jobs still running)."""
    from services.pipeline.benchmark import plan_episodes, records_of, summary

    job = _bench(gw, bench_id, key)
    spec = job["request"]
    try:
        eps, launched = records_of(gw.store.outputs(bench_id))
        items = [it for it, _ in plan_episodes(spec)]
        episodes = []
        for it in items:
            rec = eps.get(it)
            if rec is not None:
                status = "ended"
            elif it in launched:
                j = gw.store.get(launched[it])
                status = "running" if j is not None and j["status"] == "running" else "queued"
            else:
                status = "queued"
            episodes.append(
                EpisodeOut(
                    item=it,
                    job_id=launched.get(it),
                    status=status,
                    success=None if rec is None else bool(rec["success"]),
                    failure_stage=None if rec is None or rec["success"] else rec.get("failure_stage"),
                    failure=None if rec is None or rec["success"] else rec.get("failure"),
                    tool=None if rec is None else rec.get("tool"),
                    pictures=None if rec is None else rec.get("pictures"),
                )
            )
    except Exception as exc:
        raise unavailable("job store", exc) from None
    table = (
        job["result"]
        if job["status"] == "succeeded" and job.get("result")
        else summary(spec, list(eps.values()))
    )
    return BenchmarkOut(
        id=bench_id,
        status=job["status"],
        created=job["created"],
        updated=job["updated"],
        finished=job.get("finished"),
        error=job.get("error"),
        request=spec,
        total=len(items),
        done=len(eps),
        running=sum(e.status == "running" for e in episodes),
        summary=table,
        episodes=episodes,
    )


@router.post("/v1/benchmarks", response_model=BenchmarkOut, status_code=202, responses=ERRORS)
def submit_benchmark(req: BenchmarkRequest, gw: GatewayDep, key: ApiKey):
    """Run the physics benchmark as a job: 422 naming the field for an unknown method or task, a scene
    count the scene set does not have, or a method whose backend no worker serves — before anything is
    queued. Episodes run as jobs on the workers (``simulator`` queue), a few at a time."""
    from services.common.errors import InvalidInputError
    from services.pipeline.benchmark import plan_episodes
    from services.pipeline.capabilities import missing_for_benchmark

    spec = req.spec()
    try:
        n = len(plan_episodes(spec))
    except InvalidInputError as exc:
        raise HTTPException(422, str(exc)) from None
    if n > gw.settings.max_benchmark_episodes:
        raise HTTPException(
            422,
            f"methods × tasks × scenes × trials = {n} episodes; at most {gw.settings.max_benchmark_episodes}",
        )
    missing = missing_for_benchmark(gw.image_capabilities(), spec)
    if missing is not None:
        raise HTTPException(422, f"{missing[0]}: {missing[1]}")
    gw.admit(key)
    bench_id = uuid.uuid4().hex
    try:
        gw.store.create(bench_id, {"benchmark": spec}, {"key": key})
    except Exception as exc:
        raise unavailable("job store", exc) from None
    out = benchmark_out(gw, bench_id, key)
    return JSONResponse(
        out.model_dump(mode="json"), status_code=202, headers={"Location": f"/v1/benchmarks/{bench_id}"}
    )


@router.get("/v1/benchmarks/{bench_id}", response_model=BenchmarkOut, responses=NOT_FOUND)
def get_benchmark(bench_id: str, gw: GatewayDep, key: ApiKey) -> BenchmarkOut:
    """Status, the table so far (success per method and task, failures by stage, times) and every episode."""
    return benchmark_out(gw, bench_id, key)


@router.delete("/v1/benchmarks/{bench_id}", response_model=BenchmarkOut, responses=NOT_FOUND)
def cancel_benchmark(bench_id: str, gw: GatewayDep, key: ApiKey) -> BenchmarkOut:
    """Cancel: no more episodes start and the running ones are cancelled; finished ones stay."""
    from services.pipeline.benchmark import cancel_episodes

    _bench(gw, bench_id, key)
    try:
        if gw.store.finish(bench_id, "cancelled", error="cancelled by the client"):
            cancel_episodes(gw.store, bench_id, f"benchmark {bench_id} cancelled by the client")
    except Exception as exc:
        raise unavailable("job store", exc) from None
    return benchmark_out(gw, bench_id, key)


@router.get(
    "/v1/benchmarks/{bench_id}/events",
    responses={
        200: {"content": {"text/event-stream": {}}, "description": "SSE; data = EventOut JSON"},
        404: NOT_FOUND[404],
    },
)
async def benchmark_events(
    bench_id: str,
    request: Request,
    gw: GatewayDep,
    key: ApiKey,
    after: int = Query(0, ge=0, le=10**6, description="resume after this event id (or Last-Event-ID)"),
):
    """Server-sent events: ``stage_end`` with stage ``launch`` when an episode's job starts and ``episode``
    when it has ended (item = method/task/seed/trial), then the benchmark's final status."""
    from services.gateway.routes.jobs import event_stream

    await run_in_threadpool(_bench, gw, bench_id, key)
    return event_stream(gw, request, bench_id, after)


__all__ = ["router"]
