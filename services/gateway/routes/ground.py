"""``POST /v1/ground``: submit a grounding request and wait for its result."""

from __future__ import annotations

from fastapi import APIRouter, Query, Request

from services.common.schemas import JobOut
from services.common.vocab import FINAL
from services.gateway.deps import ApiKey, GatewayDep
from services.gateway.parsing import parse_ground
from services.gateway.responses import ERRORS, GROUND_BODY
from services.gateway.routes import job_response, location

router = APIRouter(tags=["grounding"])


@router.post(
    "/v1/ground",
    response_model=JobOut,
    openapi_extra=GROUND_BODY,
    responses={202: {"model": JobOut, "description": "still running: poll Location"}, **ERRORS},
)
async def ground(
    request: Request,
    gw: GatewayDep,
    key: ApiKey,
    wait: float = Query(None, ge=0, le=600, description="seconds to wait for the result (default: server's)"),
):
    """Ground an instruction and wait for the result; 202 with the job (and Location) if it takes longer."""
    record = await parse_ground(request, gw)
    gw.admit(key)
    job_id = gw.start(record, key)
    job = await gw.wait_final(
        job_id, gw.settings.default_wait if wait is None else wait, key, raw_result=True
    )
    return job_response(job, 200 if job["status"] in FINAL else 202, location(job_id))
