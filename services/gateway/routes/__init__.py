"""The gateway's routers, one module per resource: ``ground``, ``jobs``, ``batches``, ``artifacts``, ``ops``."""

from __future__ import annotations

from fastapi.responses import Response

from services.common.jobs import RawJSON
from services.common.schemas import JobOut


def job_out(job: dict) -> JobOut:
    return JobOut(**{k: job.get(k) for k in JobOut.model_fields})


def job_response(job: dict, status_code: int = 200, headers: dict | None = None) -> Response:
    """The job as ``JobOut`` JSON. A result read as ``RawJSON`` is written as stored: ``finish_job`` stored
    it in its wire form (``runner.wire_result``), so a ~100 KB result is neither parsed nor re-encoded on its
    way to the client; only the small envelope goes through the model."""
    result = job.get("result")
    if not isinstance(result, RawJSON):
        text = job_out(job).model_dump_json()
    else:
        env = job_out({**job, "result": None}).model_dump_json(exclude={"result"})
        text = env[:-1] + ',"result":' + result + "}"
    return Response(text, status_code=status_code, headers=headers, media_type="application/json")


def location(job_id: str) -> dict:
    return {"Location": f"/v1/jobs/{job_id}"}
