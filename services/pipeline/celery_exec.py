"""The Celery executor: the gateway sends a job's first stage; each stage task, when it has stored its output,
sends the next (continuation style, so no task ever waits on another). A fan-out is a chord whose items are
the stage's tasks and whose body is a join task that sends the stage after it. Tasks are sent by name, so the
gateway imports no service; workers resolve stage functions only when they run them.

Only a chord's items store a Celery result (the chord counts them); every other send says
``ignore_result``: progress lives in the job store, and a stored result costs the sender a SUBSCRIBE and the
worker a SET + PUBLISH per task.

Idempotency: outputs are stored per (job, stage, item) before the task is acknowledged, so a redelivered
task (worker killed, Redis restarted) returns the stored output and only re-sends the continuation.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor, wait

from celery import Celery, chord

from services.common.jobs import FINAL, JobStore, RedisJobStore
from services.common.settings import Settings
from services.pipeline.graph import ALL_ITEMS, BY_NAME, State, next_step
from services.pipeline.reaper import LeaseRenewer
from services.pipeline.runner import (
    FANOUT_THREADS,
    StageContext,
    StageFailedError,
    describe,
    finish_job,
    load_state,
    output_key,
    run_stage,
    with_outputs,
)

log = logging.getLogger(__name__)
MAX_RETRIES = 3
MAX_INLINE = 6


def _one_worker(store: JobStore, queue: str) -> bool:
    """At most one live worker serves ``queue`` (by heartbeats; False when they cannot be read)."""
    try:
        return len(store.workers().get(queue, [])) <= 1
    except Exception:
        return False


def transient_errors() -> tuple[type[BaseException], ...]:
    """Errors worth a retry: the broker or the store is briefly unreachable."""
    import kombu.exceptions
    import redis.exceptions

    return (
        redis.exceptions.ConnectionError,
        redis.exceptions.TimeoutError,
        redis.exceptions.BusyLoadingError,
        kombu.exceptions.OperationalError,
        ConnectionError,
    )


def dispatch(
    app: Celery,
    store: JobStore,
    job_id: str,
    after: str | None,
    state: State | None = None,
    attempt: int = 1,
) -> bool:
    """Send the stage after ``after`` (None: the first) of closed-loop attempt ``attempt``; every task
    carries its attempt. Returns False when none is left (caller finishes)."""
    state = state or load_state(store, job_id, attempt)
    step = next_step(after, state)
    while step is not None and step[0].fanout is not None:
        stage, attempt = step
        state = state if state.attempt == attempt else load_state(store, job_id, attempt)
        items = stage.fanout(state)
        if items and _one_worker(store, stage.queue):
            # One worker serves the queue: one task runs every item (on threads) and continues (no chord,
            # no join round trip, no result backend).
            app.send_task(
                f"grow2.stage.{stage.name}",
                args=[job_id, ALL_ITEMS, attempt],
                queue=stage.queue,
                ignore_result=True,
            )
            return True
        if items:
            header = [
                app.signature(f"grow2.stage.{stage.name}", args=[job_id, it, attempt], queue=stage.queue)
                for it in items
            ]
            body = app.signature(
                "grow2.join", args=[job_id, stage.name, attempt], queue=stage.queue, immutable=True
            )
            chord(header)(body)
            return True
        step = next_step(stage.name, state)  # nothing to fan out over: skip the stage
    if step is None:
        return False
    stage, attempt = step
    app.send_task(
        f"grow2.stage.{stage.name}", args=[job_id, None, attempt], queue=stage.queue, ignore_result=True
    )
    return True


def register_tasks(
    app: Celery, ctx: StageContext, store: JobStore, local_queues: tuple[str, ...] = (), lease: float = 120.0
) -> None:
    """Define ``grow2.stage.<name>`` for every stage and ``grow2.join`` on ``app`` (worker side).

    ``local_queues``: the queues this worker consumes. When the next stage is a single task on one of them,
    it runs here at once instead of going through the broker (at most ``MAX_INLINE`` in a row, to stay far
    inside the task's time limit); so does a fan-out on one of them when no other live worker serves that
    queue (its items run on ``FANOUT_THREADS`` threads here, as the embedded executor runs them). That is
    the same worker that would receive it, minus one round trip; a redelivered task re-runs nothing (outputs
    are stored) and continues the same way. The state passed along is the one this process read plus the
    outputs it stored, so a stage run inline does not read every output back.
    """
    transient = transient_errors()
    local = frozenset(local_queues)
    lease_period = max(1.0, lease / 4)

    pool: list[ThreadPoolExecutor] = []  # made on first use: a fan-out's items run on it, as embedded

    def run_items(job_id: str, stage_name: str, attempt: int, state: State) -> State | None:
        """Every item of a fan-out stage in this process, ``FANOUT_THREADS`` at a time, each seeing the state
        before the stage (as chord items and embedded items do). Returns the state with their outputs, or
        None when the job ended. Waits for every item before an error propagates."""
        items = BY_NAME[stage_name].fanout(state)
        if not pool:
            pool.append(ThreadPoolExecutor(FANOUT_THREADS, thread_name_prefix="grow2-item"))
        futures = [
            pool[0].submit(run_stage, ctx, store, job_id, stage_name, it, transient, attempt, state)
            for it in items
        ]
        wait(futures)
        outs = [f.result() for f in futures]  # the first error, if any, propagates here
        if any(o is None for o in outs):
            return None  # the job ended (cancelled or failed)
        return with_outputs(
            state, {output_key(stage_name, it, attempt): o for it, o in zip(items, outs, strict=True)}
        )

    def advance(job_id: str, after: str, attempt: int, state: State | None = None, depth: int = 0) -> None:
        """Continue after ``after``: the next stage here when it is on a local queue (``state`` is what this
        process knows: it stored the outputs it adds), else send it; finish when none is left."""
        state = state or load_state(store, job_id, attempt)
        step = next_step(after, state)
        if step is not None and step[0].queue in local and depth < MAX_INLINE:
            nxt, k = step
            st = (
                state
                if state.attempt == k
                else State.at(job_id, state.request, state.raw or state.outputs, k)
            )
            if nxt.fanout is None:
                out = run_stage(ctx, store, job_id, nxt.name, None, transient, k, st)
                if out is not None:
                    advance(
                        job_id, nxt.name, k, with_outputs(st, {output_key(nxt.name, None, k): out}), depth + 1
                    )
                return
            if _one_worker(store, nxt.queue):  # its items would queue up here anyway
                after_items = run_items(job_id, nxt.name, k, st)
                if after_items is not None:
                    advance(job_id, nxt.name, k, after_items, depth + 1)
                return
        if not dispatch(app, store, job_id, after, state, attempt):
            finish_job(ctx, store, job_id, state)

    def on_transient(task, job_id: str, where: str, exc: BaseException):
        if task.request.retries >= MAX_RETRIES:
            with contextlib.suppress(Exception):  # the store may still be down: the stall check ends the job
                store.finish(job_id, "failed", error=describe(where, exc) + f" (after {MAX_RETRIES} retries)")
            return None
        raise task.retry(exc=exc, countdown=min(2.0**task.request.retries, 10.0), max_retries=MAX_RETRIES)

    def make(stage_name: str):
        def run(self, job_id: str, item: str | None = None, attempt: int = 1) -> None:
            try:
                with LeaseRenewer(store, job_id, lease_period):  # also over the stages run inline after it
                    state = load_state(store, job_id, attempt)
                    if item == ALL_ITEMS:
                        after_items = run_items(job_id, stage_name, attempt, state)
                        if after_items is not None:
                            advance(job_id, stage_name, attempt, after_items)
                        return None
                    out = run_stage(ctx, store, job_id, stage_name, item, transient, attempt, state)
                    if out is not None and item is None:
                        advance(
                            job_id,
                            stage_name,
                            attempt,
                            with_outputs(state, {output_key(stage_name, None, attempt): out}),
                        )
            except StageFailedError:
                return None
            except transient as exc:
                return on_transient(self, job_id, stage_name, exc)
            return None

        run.__name__ = f"stage_{stage_name}"
        return app.task(name=f"grow2.stage.{stage_name}", bind=True)(run)

    for name in BY_NAME:
        make(name)

    @app.task(name="grow2.join", bind=True)
    def join(self, job_id: str, stage_name: str, attempt: int = 1) -> None:
        try:
            job = store.get(job_id)
            if job is None or job["status"] in FINAL:
                return None
            state = load_state(store, job_id, attempt)
            items = BY_NAME[stage_name].fanout(state)
            missing = [it for it in items if f"{stage_name}/{it}" not in state.outputs]
            if missing:
                store.finish(job_id, "failed", error=f"{stage_name}: items {missing} ended without output")
                return None
            advance(job_id, stage_name, attempt, state)
        except StageFailedError:
            return None
        except transient as exc:
            return on_transient(self, job_id, f"{stage_name} (join)", exc)
        return None


def submit(app: Celery, store: JobStore, job_id: str) -> None:
    """Gateway side: send the first stage of a job that the store already holds."""
    if not dispatch(app, store, job_id, None):
        store.finish(job_id, "failed", error="the stage graph has no stage for this request")


class Heartbeat(threading.Thread):
    """Writes ``grow2:worker:<queue>:<name>`` every ``period`` s with a TTL of 3 periods (``/readyz``)."""

    def __init__(self, store: RedisJobStore, queues: list[str], info: dict, period: float = 5.0) -> None:
        super().__init__(daemon=True, name="grow2-heartbeat")
        self.store, self.queues, self.info, self.period = store, queues, info, period
        self.name_ = f"{socket.gethostname()}-{os.getpid()}"
        self._stop = threading.Event()

    def beat(self) -> None:
        for q in self.queues:
            self.store.heartbeat(q, self.name_, {**self.info, "time": time.time()}, ttl=3 * self.period)

    def run(self) -> None:
        while not self._stop.is_set():
            try:
                self.beat()
            except Exception:  # the broker is down: keep trying, /readyz shows no worker meanwhile
                log.warning("heartbeat failed", exc_info=True)
            self._stop.wait(self.period)

    def stop(self) -> None:
        self._stop.set()


def worker_app(settings: Settings, queues: list[str]) -> tuple[Celery, StageContext, RedisJobStore, dict]:
    """A Celery app with every task registered and the backends of ``queues`` loaded (models load once).
    Returns the heartbeat's info: ``models`` (queue → backend label) and ``capabilities``."""
    from services.common.celery_app import make_celery
    from services.pipeline import capabilities
    from services.pipeline.runner import context_for

    app = make_celery(settings)
    store = RedisJobStore(settings.broker_url, settings.job_ttl, stall_after=settings.stall_after)
    ctx = context_for(settings)
    register_tasks(app, ctx, store, tuple(queues), settings.lease)
    info = {"models": capabilities.warm(ctx, queues), "capabilities": capabilities.capabilities(queues)}
    return app, ctx, store, info
