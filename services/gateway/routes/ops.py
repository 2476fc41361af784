"""Operations: liveness, readiness (broker and a live worker per queue) and Prometheus metrics."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse, PlainTextResponse

from services.common.schemas import Health, Readiness
from services.common.vocab import QUEUES
from services.gateway.deps import GatewayDep

router = APIRouter(tags=["operations"])


@router.get("/healthz", response_model=Health)
def healthz() -> Health:
    """Liveness (the process answers)."""
    return Health()


@router.get("/readyz", response_model=Readiness, responses={503: {"model": Readiness}})
def readyz(gw: GatewayDep):
    """Readiness: the broker answers and every queue has a live worker (Celery mode)."""
    disk = gw.artifacts_writable()
    if not gw.celery_mode:
        body = Readiness(ready=disk is None, mode="embedded", detail=disk or "stages run in-process")
        return body if disk is None else JSONResponse(body.model_dump(), status_code=503)
    ok = gw.store.ping()
    workers = gw.store.workers() if ok else {}
    counts = {q: len(workers.get(q, [])) for q in QUEUES}
    models = {
        q: str(w[0].get("models", {}).get(q, ""))
        for q, w in workers.items()
        if w and w[0].get("models", {}).get(q)
    }
    missing = [q for q, n in counts.items() if n == 0]
    ready = ok and not missing and disk is None
    detail = (
        "" if ready else ("broker unreachable" if not ok else disk or f"no worker on {', '.join(missing)}")
    )
    body = Readiness(ready=ready, mode="celery", broker=ok, workers=counts, models=models, detail=detail)
    return body if ready else JSONResponse(body.model_dump(), status_code=503)


@router.get("/metrics", response_class=PlainTextResponse)
def metrics(gw: GatewayDep) -> str:
    """Prometheus text: requests, stage latencies, job outcomes, active jobs, queue depths."""
    lines = ["# TYPE grow2_requests_total counter"]
    for (m, r, s), n in gw.counters.snapshot():
        lines.append(f'grow2_requests_total{{method="{m}",route="{r}",status="{s}"}} {n}')
    try:
        m = gw.store.metrics()
    except Exception:
        m = {"stage_sum": {}, "stage_count": {}, "outcomes": {}, "active": 0}
    lines.append("# TYPE grow2_stage_seconds summary")
    for k in sorted(m["stage_sum"]):
        lines.append(f'grow2_stage_seconds_sum{{stage="{k}"}} {m["stage_sum"][k]:.6f}')
        lines.append(f'grow2_stage_seconds_count{{stage="{k}"}} {m["stage_count"].get(k, 0)}')
    lines.append("# TYPE grow2_jobs_total counter")
    lines += [f'grow2_jobs_total{{status="{k}"}} {v}' for k, v in sorted(m["outcomes"].items())]
    lines += ["# TYPE grow2_active_jobs gauge", f"grow2_active_jobs {m['active']}"]
    if gw.celery_mode:
        try:
            depths = gw.queue_depths()
            lines.append("# TYPE grow2_queue_depth gauge")
            lines += [f'grow2_queue_depth{{queue="{q}"}} {n}' for q, n in depths.items()]
        except Exception:
            pass
    return "\n".join(lines) + "\n"
