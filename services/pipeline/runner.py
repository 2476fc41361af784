"""One idempotent ``run_stage`` shared by both executors, and the in-process (embedded) executor.

``run_stage`` skips a job that has ended (cancelled or failed), returns a stored output when the (stage,
item) already ran (a redelivered task), and otherwise calls the stage function and stores its output once.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from pathlib import Path
from typing import Any

from services.common.artifacts import ArtifactStore
from services.common.jobs import FINAL, JobStore
from services.common.schemas import JobOut
from services.common.settings import Settings
from services.common.vocab import attempt_key
from services.pipeline.graph import BY_NAME, State, finish_fn, next_step, resolve

log = logging.getLogger(__name__)
FANOUT_THREADS = 4  # a fan-out's items run on this many threads in one process (both executors)


class StageContext:
    """What stage functions get besides the state: the artifact store and a per-process cache of loaded
    backends (models load once per worker). Backends read their own settings (each service's config.py)."""

    def __init__(self, artifacts: ArtifactStore) -> None:
        self.artifacts = artifacts
        self._cache: dict[str, Any] = {}
        self._lock = threading.Lock()

    def cached(self, key: str, factory: Any) -> Any:
        """``factory()`` once per process for ``key`` (thread-safe)."""
        with self._lock:
            if key not in self._cache:
                self._cache[key] = factory()
            return self._cache[key]


@lru_cache(maxsize=8)
def _context(root: str) -> StageContext:
    return StageContext(ArtifactStore(Path(root)))


def context_for(settings: Settings) -> StageContext:
    """One StageContext per process and artifact folder."""
    return _context(str(Path(settings.artifacts_dir).resolve()))


class StageFailedError(Exception):
    """A stage raised; the job has already been failed with this message."""


def describe(stage: str, exc: BaseException) -> str:
    return f"{stage}: {type(exc).__name__}: {exc}"


def load_state(store: JobStore, job_id: str, attempt: int | None = None) -> State:
    """The job's state in closed-loop attempt ``attempt`` (None: the latest that stored anything)."""
    return State.at(job_id, store.request(job_id), store.outputs(job_id), attempt)


def with_outputs(state: State, outputs: dict[str, Any]) -> State:
    """``state`` plus stored outputs (full keys, as ``output_key`` names them) that this process wrote or
    read back: the next stage's state without reading every output from the store again."""
    return State.at(state.job_id, state.request, {**(state.raw or state.outputs), **outputs}, state.attempt)


def output_key(stage_name: str, item: str | None, attempt: int) -> str:
    """The stored key of a (stage, item) of closed-loop attempt ``attempt``."""
    stored = attempt_key(stage_name, attempt)
    return stored if item is None else f"{stored}/{item}"


def run_stage(
    ctx: StageContext,
    store: JobStore,
    job_id: str,
    stage_name: str,
    item: str | None = None,
    transient: tuple[type[BaseException], ...] = (),
    attempt: int = 1,
    state: State | None = None,
) -> Any:
    """Run one (stage, item) of closed-loop attempt ``attempt`` of a job; returns its stored output, or None
    when the job has already ended. Stored as ``attempt_key(stage, attempt)[/item]``, so a redelivered task
    of attempt 2 returns attempt 2's output and never redoes attempt 1.

    ``state``: the job's state of that attempt when the caller has it (it read it, or built it with
    :func:`with_outputs` from what it stored); otherwise it is read from the store. When another process
    stored this (stage, item) first, its output is the one returned.

    Errors in ``transient`` propagate (the executor retries); any other error fails the job and raises
    :class:`StageFailedError`.
    """
    job = store.get(job_id)
    if job is None or job["status"] in FINAL:
        return None
    if state is None or state.attempt != attempt:
        state = load_state(store, job_id, attempt)
    stored = attempt_key(stage_name, attempt)
    key = output_key(stage_name, item, attempt)
    if key in state.raw:
        return state.raw[key]
    if not store.stage_start(job_id, stored, item):
        return None
    stage = BY_NAME[stage_name]
    t0 = time.perf_counter()
    try:
        out = stage.resolve()(ctx, state, item)
    except transient:
        raise
    except Exception as exc:
        reason = describe(key, exc)
        log.warning("job %s failed in %s", job_id, key, exc_info=True)
        store.finish(job_id, "failed", error=reason)
        raise StageFailedError(reason) from exc
    if not store.stage_end(job_id, stored, item, out, time.perf_counter() - t0):
        out = store.outputs(job_id).get(key, out)  # a redelivered copy stored first: keep one answer
    return out


@lru_cache(maxsize=1)
def _result_adapter():
    from pydantic import TypeAdapter

    return TypeAdapter(JobOut.model_fields["result"].annotation)


def wire_result(result: dict) -> dict:
    """The result as clients get it (``JobOut.result``: a grounding result with its schema's defaults
    filled in, any other result as it is), validated once here so that reads pass the stored text on."""
    a = _result_adapter()
    return a.dump_python(a.validate_python(result), mode="json")


def finish_job(ctx: StageContext, store: JobStore, job_id: str, state: State | None = None) -> None:
    """Assemble the result from the state (``state``: the job's outputs as the caller knows them; else read)
    and write the final status (once)."""
    if state is None:
        state = load_state(store, job_id)
    else:  # the latest attempt's view, as load_state(…, None) gives
        state = State.at(job_id, state.request, state.raw or state.outputs)
    try:
        result = resolve(finish_fn(state))(ctx, state, store.events(job_id))
    except Exception as exc:
        store.finish(job_id, "failed", error=describe("finish", exc))
        return
    try:
        store.finish(job_id, "succeeded", result=wire_result(result))
    except ValueError as exc:  # a NaN or infinity somewhere in the result: not JSON a client can read
        store.finish(job_id, "failed", error=describe("finish", exc))


def run_inline(
    ctx: StageContext, store: JobStore, job_id: str, pool: ThreadPoolExecutor | None = None
) -> None:
    """Embedded executor: every stage in this process, fan-out items on a thread pool."""
    after: str | None = None
    attempt = 1
    own = pool is None
    pool = pool or ThreadPoolExecutor(FANOUT_THREADS, thread_name_prefix="grow2-stage")
    try:
        while True:
            job = store.get(job_id)
            if job is None or job["status"] in FINAL:
                return
            step = next_step(after, load_state(store, job_id, attempt))
            if step is None:
                finish_job(ctx, store, job_id)
                return
            stage, attempt = step
            state = load_state(store, job_id, attempt)
            try:
                if stage.fanout is None:
                    run_stage(ctx, store, job_id, stage.name, attempt=attempt)
                else:
                    items = stage.fanout(state)
                    list(
                        pool.map(
                            lambda it, s=stage, k=attempt: run_stage(
                                ctx, store, job_id, s.name, it, attempt=k
                            ),
                            items,
                        )
                    )
            except StageFailedError:
                return
            except Exception as exc:  # a bug in a fan-out rule or the store: the job must still end
                store.finish(job_id, "failed", error=describe(stage.name, exc))
                return
            after = stage.name
    finally:
        if own:
            pool.shutdown(wait=True)


def run_embedded(ctx: StageContext, record: dict, job_id: str = "embedded") -> dict:
    """Create a job from ``record`` in a fresh in-memory store and run it here; returns the ended job
    (status, error, result) and, under ``"events"``, its events."""
    from services.common.jobs import MemoryJobStore

    store = MemoryJobStore()
    store.create(job_id, record)
    run_inline(ctx, store, job_id)
    return {**store.get(job_id), "events": store.events(job_id)}
