"""The gateway's routers, one module per resource: ``ground``, ``jobs``, ``batches``, ``artifacts``, ``ops``."""

from __future__ import annotations

from services.common.schemas import JobOut


def job_out(job: dict) -> JobOut:
    return JobOut(**{k: job.get(k) for k in JobOut.model_fields})


def location(job_id: str) -> dict:
    return {"Location": f"/v1/jobs/{job_id}"}
