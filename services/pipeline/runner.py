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
from services.common.settings import Settings
from services.common.vocab import attempt_key
from services.pipeline.graph import BY_NAME, State, finish_fn, next_step, resolve

log = logging.getLogger(__name__)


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


def run_stage(
    ctx: StageContext,
    store: JobStore,
    job_id: str,
    stage_name: str,
    item: str | None = None,
    transient: tuple[type[BaseException], ...] = (),
    attempt: int = 1,
) -> Any:
    """Run one (stage, item) of closed-loop attempt ``attempt`` of a job; returns its output, or None when
    the job has already ended. Stored as ``attempt_key(stage, attempt)[/item]``, so a redelivered task of
    attempt 2 returns attempt 2's output and never redoes attempt 1.

    Errors in ``transient`` propagate (the executor retries); any other error fails the job and raises
    :class:`StageFailedError`.
    """
    job = store.get(job_id)
    if job is None or job["status"] in FINAL:
        return None
    state = load_state(store, job_id, attempt)
    stored = attempt_key(stage_name, attempt)
    key = stored if item is None else f"{stored}/{item}"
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
    store.stage_end(job_id, stored, item, out, time.perf_counter() - t0)
    return out


def finish_job(ctx: StageContext, store: JobStore, job_id: str) -> None:
    """Assemble the result from the state and write the final status (once)."""
    state = load_state(store, job_id)
    try:
        result = resolve(finish_fn(state))(ctx, state, store.events(job_id))
    except Exception as exc:
        store.finish(job_id, "failed", error=describe("finish", exc))
        return
    store.finish(job_id, "succeeded", result=result)


def run_inline(
    ctx: StageContext, store: JobStore, job_id: str, pool: ThreadPoolExecutor | None = None
) -> None:
    """Embedded executor: every stage in this process, fan-out items on a thread pool."""
    after: str | None = None
    attempt = 1
    own = pool is None
    pool = pool or ThreadPoolExecutor(4, thread_name_prefix="grow2-stage")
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
