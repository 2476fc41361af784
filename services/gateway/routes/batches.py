"""Batches: many grounding requests at once (JSON), or one job per scene folder of an archive."""

from __future__ import annotations

import uuid
from collections import defaultdict

from fastapi import APIRouter, HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import ValidationError

from services.common.schemas import BatchItem, BatchOut, BatchRequest, ErrorOut, GroundFields, GroundRequest
from services.gateway.archives import scene_folders
from services.gateway.deps import ApiKey, GatewayDep
from services.gateway.parsing import form_file, form_json, normalise
from services.gateway.responses import ARCHIVE_BODY, ERRORS
from services.gateway.runtime import Gateway, unavailable

router = APIRouter(tags=["batches"])


def batch_out(gw: Gateway, batch_id: str, key: str | None = None) -> BatchOut:
    """Counts by status and every item; each job read through the store (so the stall rule applies); 404
    for another key's batch."""
    try:
        rec = gw.store.get_batch(batch_id) if len(batch_id) <= 64 else None
        if rec is None or (key is not None and rec.get("key", key) != key):
            raise HTTPException(404, f"no batch {batch_id!r}")
        items, counts = [], defaultdict(int)
        jobs = iter(rec["jobs"])
        for i in range(len(rec["jobs"]) + len(rec["errors"])):
            if i in rec["errors"]:
                items.append(BatchItem(index=i, job_id=None, status="rejected", error=rec["errors"][i]))
            else:
                jid = next(jobs)
                j = gw.store.get(jid) or {"status": "failed", "error": "job record expired"}
                items.append(BatchItem(index=i, job_id=jid, status=j["status"], error=j.get("error")))
            counts[items[-1].status] += 1
    except HTTPException:
        raise
    except Exception as exc:
        raise unavailable("job store", exc) from None
    return BatchOut(id=batch_id, counts=dict(counts), items=items)


def create_batch(gw: Gateway, records: list[dict | str], key: str) -> BatchOut:
    """``records``: a job record, or a string saying why that item was rejected."""
    gw.admit(key, sum(isinstance(r, dict) for r in records))
    batch_id = uuid.uuid4().hex
    ids, errors = [], {}
    for i, r in enumerate(records):
        if isinstance(r, str):
            errors[i] = r
        else:
            ids.append(gw.start(r, key, batch_id))
    try:
        gw.store.create_batch(batch_id, ids, errors, key)
    except Exception as exc:
        raise unavailable("job store", exc) from None
    return batch_out(gw, batch_id, key)


def accepted(batch: BatchOut) -> JSONResponse:
    return JSONResponse(
        batch.model_dump(mode="json"), status_code=202, headers={"Location": f"/v1/batches/{batch.id}"}
    )


@router.post("/v1/batches", response_model=BatchOut, status_code=202, responses=ERRORS)
async def batch(req: BatchRequest, gw: GatewayDep, key: ApiKey):
    """Many requests at once; an item that fails validation is reported per item, the others run."""
    if len(req.requests) > gw.settings.max_batch:
        raise HTTPException(422, f"requests: at most {gw.settings.max_batch} per batch")

    def norm(r: GroundRequest) -> dict | str:
        try:
            return normalise(r, gw)
        except HTTPException as exc:
            return f"{exc.status_code}: {exc.detail}"

    records = [await run_in_threadpool(norm, r) for r in req.requests]
    return accepted(await run_in_threadpool(create_batch, gw, records, key))


@router.post(
    "/v1/batches/archive",
    response_model=BatchOut,
    status_code=202,
    responses=ERRORS,
    openapi_extra=ARCHIVE_BODY,
)
async def batch_archive(request: Request, gw: GatewayDep, key: ApiKey):
    """An archive of scene-kit scene folders (each with scene.json); one job per folder."""
    form = await request.form()
    try:
        base = GroundFields(options=form_json(form, "options") or {}).record()
    except (ValidationError, TypeError) as exc:
        raise HTTPException(422, f"options: {exc}") from None
    # Reading, checking, re-packing and hashing run on a worker thread: the event loop stays free.
    records = await run_in_threadpool(_archive_records, gw, form, base)
    return accepted(await run_in_threadpool(create_batch, gw, records, key))


def _archive_records(gw: Gateway, form, base: dict) -> list[dict | str]:
    s = gw.settings
    data = form_file(form, "archive")
    # Parsing and checking the members is pure-Python work that would hold the GIL (and so the event loop)
    # for seconds: it runs in a helper process; this thread only waits.
    folders = (
        gw.archive_pool()
        .submit(scene_folders, data, s.max_batch, s.max_archive_bytes, s.max_archive_members, s.max_pixels)
        .result()
    )
    return [
        {**base, "scene": {"archive": gw.put_artifact(tar, "application/x-tar"), "folder": name}}
        for name, tar in folders
    ]


@router.get("/v1/batches/{batch_id}", response_model=BatchOut, responses={404: {"model": ErrorOut}})
def batch_status(batch_id: str, gw: GatewayDep, key: ApiKey) -> BatchOut:
    """Counts by status and each item's job id, status and error."""
    return batch_out(gw, batch_id, key)
