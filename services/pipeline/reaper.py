"""Recovery that does not wait for the broker's visibility timeout: a job whose progress lease expired
(no stage started, ended or renewed its lease for ``lease`` seconds) has its pending stage re-sent.

A job whose pending stage's queue still holds messages while a live worker serves that queue is waiting its
turn, not lost, and is left alone. What is pending is computed from the job's stored outputs and the stage graph alone — the first stage whose
outputs are incomplete, and its missing items — so a task lost with a killed worker, a fan-out join lost with
Celery's chord state, a continuation that could not be published while Redis restarted: all look the same
and are all recovered the same way. A job whose pending queue has no live worker is failed at once (one
lease), naming the queue: a re-send would reach nobody. Re-sending is safe because ``run_stage`` is idempotent (outputs are
stored once per (job, stage, item)). After ``max_resends`` re-sends without progress the job is failed with
a reason naming the stage and its queue. A running stage renews its job's lease (``LeaseRenewer``), so a
long stage is not re-sent while its worker is alive.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time

from services.common.jobs import FINAL
from services.common.stage_io import State, attempt_failure
from services.pipeline.graph import (
    ALL_ITEMS,
    BY_NAME,
    LOOP_BACK,
    max_attempts,
    stages_for,
)

log = logging.getLogger(__name__)


def pending(state: State) -> list[tuple[str, str, str | None]]:
    """(stage, queue, item) tasks a job is waiting for in ``state``'s closed-loop attempt: the first
    applicable stage with a missing output — or, when the attempt failed and the loop goes round, the next
    attempt's ``select`` (see :func:`pending_attempt`)."""
    for st in stages_for(state):
        if not st.applies(state):
            continue
        if st.fanout is None:
            if not state.has(st.name):
                return [(st.name, st.queue, None)]
            continue
        items = st.fanout(state)
        missing = [it for it in items if not state.has(f"{st.name}/{it}")]
        if missing:
            return [(st.name, st.queue, it) for it in missing]
    return []


def pending_attempt(state: State) -> tuple[int, list[tuple[str, str, str | None]]]:
    """(attempt, tasks) a job waits for: the next attempt's ``select`` when its latest attempt failed and
    the loop goes round, else the latest attempt's pending tasks."""
    if attempt_failure(state) is not None and state.attempt < max_attempts(state):
        return state.attempt + 1, [(LOOP_BACK, BY_NAME[LOOP_BACK].queue, None)]
    return state.attempt, pending(state)


def reap_once(app, store, lease: float, max_resends: int, now: float | None = None) -> dict[str, int]:
    """One pass over the active jobs; returns how many were re-sent, failed and finished."""
    from services.pipeline.runner import context_for, finish_job, load_state

    now = time.time() if now is None else now
    stats = {"resent": 0, "failed": 0, "finished": 0, "waiting": 0}
    live = {q for q, ws in store.workers().items() if ws}
    queues = sorted({st.queue for st in BY_NAME.values()})
    depth = store.queue_depths(queues) if hasattr(store, "queue_depths") else {}
    for job_id in store.active_ids():
        job = store.get(job_id)  # also applies the stall rule
        if job is None or job["status"] in FINAL or now - float(job["updated"]) <= lease:
            continue
        state = load_state(store, job_id)
        if "benchmark" in state.request:  # no stage graph: the gateway's feeder owns it and renews it
            continue
        attempt, todo = pending_attempt(state)
        if not todo:  # every output is there but the final write was lost
            from services.common.settings import get_settings

            finish_job(context_for(get_settings()), store, job_id)
            stats["finished"] += 1
            continue
        stage, queue, _ = todo[0]
        if queue in live and depth.get(queue, 0) > 0:  # probably waiting its turn behind other jobs
            stats["waiting"] += 1
            continue
        if queue not in live:  # nobody would receive a re-send: say so now, within one lease
            store.finish(
                job_id,
                "failed",
                error=f"{stage}: no progress for {lease:.0f} s (no live worker for queue {queue!r})",
            )
            stats["failed"] += 1
            continue
        n = store.add_resend(job_id)
        if n > max_resends:
            store.finish(
                job_id,
                "failed",
                error=f"{stage}: no progress for {lease:.0f} s after {max_resends} re-send(s) "
                + (
                    "(a worker of queue {!r} was lost?)"
                    if queue in live
                    else "(no live worker for queue {!r})"
                ).format(queue),
            )
            stats["failed"] += 1
            continue
        # One task for the missing items of a fan-out: it runs them and continues (a lost chord's join
        # is not needed); a single stage is re-sent as it was.
        app.send_task(
            f"grow2.stage.{stage}",
            args=[job_id, ALL_ITEMS if todo[0][2] is not None else None, attempt],
            queue=queue,
        )
        store.touch(job_id)
        log.warning("job %s: lease expired, re-sent %s (%d/%d)", job_id, [t[0] for t in todo], n, max_resends)
        stats["resent"] += 1
    return stats


class Reaper(threading.Thread):
    """Runs ``reap_once`` every ``interval`` s (one process at a time, by a store lock)."""

    def __init__(self, app, store, lease: float, max_resends: int, interval: float) -> None:
        super().__init__(daemon=True, name="grow2-reaper")
        self.app, self.store = app, store
        self.lease, self.max_resends, self.interval = lease, max_resends, interval
        self._stop = threading.Event()

    def run(self) -> None:
        while not self._stop.wait(self.interval):
            try:
                if self.store.try_lock("reaper", max(self.interval, 60.0)):
                    try:
                        reap_once(self.app, self.store, self.lease, self.max_resends)
                    finally:
                        self.store.unlock("reaper")
            except Exception:  # the store or the broker is down: try again next round
                log.warning("reaper round failed", exc_info=True)

    def stop(self) -> None:
        self._stop.set()


class LeaseRenewer:
    """Context manager: renews a job's lease every ``period`` s while a stage runs."""

    def __init__(self, store, job_id: str, period: float) -> None:
        self.store, self.job_id, self.period = store, job_id, period
        self._stop = threading.Event()

    def __enter__(self) -> LeaseRenewer:
        def loop() -> None:
            while not self._stop.wait(self.period):
                with contextlib.suppress(Exception):  # the store is down: the next renewal may work
                    self.store.touch(self.job_id)

        self._t = threading.Thread(target=loop, daemon=True, name="grow2-lease")
        self._t.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
