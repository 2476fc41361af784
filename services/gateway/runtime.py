"""The gateway's runtime: the job store, artifacts and executor of one app, and what the routes do with
them (admission, starting a job, reading and waiting on it, the image capability check).

Celery mode (``GROW2_BROKER_URL`` set): jobs go to Redis and the first stage to the broker; the gateway
imports no service. Embedded mode: a memory store and a thread pool running the stage graph in-process.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from fastapi import HTTPException

from services.common.artifacts import ArtifactStore, remove_expired_job_artifacts
from services.common.jobs import MemoryJobStore, RedisJobStore
from services.common.jobs.base import artifact_ids
from services.common.settings import Settings
from services.common.vocab import FINAL, QUEUES
from services.gateway.middleware import RequestCounters


def unavailable(what: str, exc: BaseException | str) -> HTTPException:
    """503 + Retry-After for a store or broker that is down."""
    return HTTPException(503, f"{what} unavailable: {exc}", headers={"Retry-After": "5"})


class Gateway:
    """One app's state; ``app.state.gateway``. Times in seconds."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.artifacts = ArtifactStore(settings.artifacts_dir)
        self.counters = RequestCounters()
        self.store: RedisJobStore | MemoryJobStore
        self.celery: Any = None
        self.pool: ThreadPoolExecutor | None = None
        self._archive_pool = None
        self._pool_lock = threading.Lock()
        if self.celery_mode:
            from services.common.celery_app import make_celery

            self.store = RedisJobStore(
                settings.broker_url, settings.job_ttl, stall_after=settings.stall_after
            )
            self.celery = make_celery(settings)
            from services.pipeline.reaper import Reaper

            self.reaper = Reaper(
                self.celery, self.store, settings.lease, settings.max_resends, settings.reaper_interval
            )
            self.reaper.start()
        else:
            self.store = MemoryJobStore(stall_after=settings.stall_after)
            self.pool = ThreadPoolExecutor(settings.embedded_workers, thread_name_prefix="grow2-job")

    def archive_pool(self):
        """A small process pool (spawned on first use) for archive parsing; see routes/batches.py."""
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with self._pool_lock:
            if self._archive_pool is None:
                self._archive_pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"))
            return self._archive_pool

    def close(self) -> None:
        """Stop the background threads (the reaper, the artifact sweeper, the benchmark feeder) and the
        archive process pool."""
        if self._archive_pool is not None:
            self._archive_pool.shutdown(wait=False, cancel_futures=True)
        if getattr(self, "reaper", None) is not None:
            self.reaper.stop()
        if getattr(self, "_sweeper_stop", None) is not None:
            self._sweeper_stop.set()
        if getattr(self, "_feeder_stop", None) is not None:
            self._feeder_stop.set()

    @property
    def celery_mode(self) -> bool:
        return self.settings.broker_url is not None

    # ------------------------------------------------------------------------------------ admission
    def admit(self, key: str, n: int = 1) -> None:
        """Rate limit (429) and the bounded number of active jobs (503) for ``n`` new jobs of ``key``."""
        s = self.settings
        try:
            wait = self.store.hit_rate_limit(key, s.rate_limit_per_minute, n)  # spends nothing when refused
            if wait is not None:
                raise HTTPException(
                    429,
                    f"rate limit of {s.rate_limit_per_minute} jobs/min",
                    {"Retry-After": str(int(wait) + 1)},
                )
            if self.store.active_count() + n > s.max_active_jobs:
                raise HTTPException(
                    503, f"queue full ({s.max_active_jobs} active jobs)", headers={"Retry-After": "5"}
                )
        except HTTPException:
            raise
        except Exception as exc:
            raise unavailable("job store", exc) from None

    def image_capabilities(self) -> dict[str, bool]:
        """What the services can do with an uploaded image: from the live workers' heartbeats (Celery mode)
        or from this process's own services (embedded mode)."""
        from services.pipeline import capabilities

        if not self.celery_mode:
            return capabilities.capabilities(list(capabilities.HOOKS))
        try:
            workers = self.store.workers()
        except Exception as exc:
            raise unavailable("job store", exc) from None
        return capabilities.merge([w.get("capabilities", {}) for ws in workers.values() for w in ws])

    def check_images(self) -> None:
        """501 unless the services can name and segment objects in an uploaded image."""
        from services.pipeline.capabilities import missing_for_images

        missing = missing_for_images(self.image_capabilities())
        if missing:
            where = "no live worker reports" if self.celery_mode else "this server has"
            raise HTTPException(
                501,
                "this server grounds scene-kit scenes only; images need "
                + " and ".join(missing)
                + f" ({where} none; README, 'Real models on a GPU server')",
            )

    # ------------------------------------------------------------------------------------ jobs
    def start(self, record: dict, key: str, batch: str | None = None) -> str:
        """Create the job and hand it to the executor; 503 when the store or the broker is down."""
        job_id = uuid.uuid4().hex
        meta = {"key": key} if batch is None else {"key": key, "batch": batch}
        try:
            self._launch(job_id, record, meta)
            self.store.own_artifacts(key, artifact_ids(record))  # the uploaded inputs
        except Exception as exc:
            with contextlib.suppress(Exception):  # the store may be what is down
                self.store.finish(job_id, "failed", error=f"could not be queued: {exc}")
            raise unavailable("broker", exc) from None
        return job_id

    def start_episode(self, record: dict, key: str, benchmark: str) -> str:
        """A benchmark's episode as a job of the benchmark's key (no admission: the benchmark was admitted
        and its feeder bounds how many run at once)."""
        job_id = uuid.uuid4().hex
        self._launch(job_id, record, {"key": key, "benchmark": benchmark})
        return job_id

    def _launch(self, job_id: str, record: dict, meta: dict) -> None:
        """Create the job record and submit it (Celery, or the embedded pool)."""
        self.store.create(job_id, record, meta)
        if self.celery is not None:
            from services.pipeline.celery_exec import submit

            submit(self.celery, self.store, job_id)
        else:
            from services.pipeline.runner import context_for, run_inline

            self.pool.submit(run_inline, context_for(self.settings), self.store, job_id)

    def benchmark_window(self) -> int:
        """Episodes in flight per benchmark: the setting, else twice the live simulator workers (embedded:
        the job pool's size)."""
        if self.settings.benchmark_window:
            return self.settings.benchmark_window
        if not self.celery_mode:
            return self.settings.embedded_workers
        return max(1, 2 * len(self.store.workers().get("simulator", [])))

    def start_feeder(self) -> None:
        """A daemon thread running ``services.pipeline.benchmark.feed_once`` for every active benchmark
        every ``benchmark_interval`` s (one gateway at a time, by a store lock)."""
        import logging
        import threading

        from services.pipeline.benchmark import feed_once

        s, log = self.settings, logging.getLogger(__name__)
        stop = self._feeder_stop = threading.Event()
        kinds: dict[str, bool] = {}  # job id → is a benchmark
        down = [False]
        plans: dict = {}

        def loop() -> None:
            while not stop.wait(s.benchmark_interval):
                try:
                    if not self.store.try_lock("benchmarks", max(s.benchmark_interval, 60.0)):
                        continue
                    try:
                        feed_round()
                    finally:
                        self.store.unlock("benchmarks")
                    down[0] = False
                except Exception:  # the store is down: next round (logged once per outage)
                    if not down[0]:
                        log.warning("benchmark feeder round failed", exc_info=True)
                    down[0] = True

        def feed_round() -> None:
            ids = self.store.active_ids()
            for jid in list(kinds):
                if jid not in ids:
                    del kinds[jid]
            window = None
            for jid in ids:
                if jid not in kinds:
                    try:
                        kinds[jid] = "benchmark" in self.store.request(jid)
                    except KeyError:
                        continue
                if kinds[jid]:
                    window = self.benchmark_window() if window is None else window
                    try:
                        feed_once(self.store, jid, self.start_episode, window, plans)
                    except (ValueError, KeyError, TypeError) as exc:  # its own fault: it ends
                        log.warning("benchmark %s failed", jid, exc_info=True)
                        self.store.finish(jid, "failed", error=f"benchmark: {type(exc).__name__}: {exc}")

        threading.Thread(target=loop, daemon=True, name="grow2-benchmark-feeder").start()

    def get_job(self, job_id: str, key: str | None = None, raw_result: bool = False) -> dict:
        """The job (the store applies the stall rule); 404 when there is none or ``key`` does not own it
        (another key's job is indistinguishable from a missing one). ``raw_result``: the result may be its
        stored JSON text (``RawJSON``), for routes that only pass it on (``routes.job_response``)."""
        try:
            job = self.store.get(job_id, raw_result) if len(job_id) <= 64 else None
        except Exception as exc:
            raise unavailable("job store", exc) from None
        if job is None or (key is not None and job.get("key", key) != key):
            raise HTTPException(404, f"no job {job_id!r}")
        return job

    def owns_artifact(self, key: str, artifact_id: str) -> bool:
        """Without API keys every artifact is everyone's; with them, only those of the key's jobs."""
        if not self.settings.keys:
            return True
        try:
            return self.store.owns_artifact(key, artifact_id)
        except Exception as exc:
            raise unavailable("job store", exc) from None

    async def wait_final(
        self, job_id: str, wait: float, key: str | None = None, raw_result: bool = False
    ) -> dict:
        """The job once it has ended, or as it is after ``wait`` s. Woken by the job's final write (no
        polling); re-read at least every 2 s so a stalled job is failed rather than waited on."""
        deadline = time.monotonic() + wait
        while True:
            job = self.get_job(job_id, key, raw_result)
            left = deadline - time.monotonic()
            if job["status"] in FINAL or left <= 0:
                return job
            try:
                await self.store.await_final(job_id, min(left, 2.0))
            except Exception:  # the store is down or restarting: back off, and let get_job report it
                await asyncio.sleep(min(left, 0.1))

    def start_sweeper(self) -> None:
        """A daemon thread applying artifact retention now and every ``artifact_sweep_interval`` s."""
        import logging
        import threading

        s, log = self.settings, logging.getLogger(__name__)
        stop = self._sweeper_stop = threading.Event()

        def loop() -> None:
            while not stop.is_set():
                try:
                    n = self.sweep_expired_jobs_artifacts()
                    st = self.artifacts.sweep(s.artifact_max_age, s.artifact_max_bytes)
                    if st["removed"]:
                        log.info("artifact retention: removed %s, kept %s (%s bytes)", *st.values())
                    if n:
                        log.info("artifacts of expired jobs removed: %s", n)
                except OSError:
                    log.warning("artifact retention sweep failed", exc_info=True)
                except Exception:  # the job store is down: try again next round
                    log.warning("artifact retention could not read the job store", exc_info=True)
                stop.wait(s.artifact_sweep_interval)

        threading.Thread(target=loop, daemon=True, name="grow2-artifact-sweeper").start()

    def sweep_expired_jobs_artifacts(self, now: float | None = None, grace: float = 3600.0) -> int:
        """Remove the artifacts of expired job records; see ``remove_expired_job_artifacts``."""
        return remove_expired_job_artifacts(self.store, self.artifacts, now, grace)

    def put_artifact(self, data: bytes, media_type: str) -> str:
        """Store an upload; 503 when the artifact store cannot be written (full or read-only disk)."""
        try:
            return self.artifacts.put(data, media_type)
        except OSError as exc:
            raise unavailable("artifact store", exc) from None

    def artifacts_writable(self) -> str | None:
        """None when a file can be written in the artifact folder, else why not."""
        import tempfile

        try:
            self.artifacts.root.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=self.artifacts.root, prefix=".probe-"):
                pass
        except OSError as exc:
            return f"artifact store not writable: {exc}"
        return None

    def queue_depths(self) -> dict[str, int]:
        return self.store.queue_depths(list(QUEUES)) if self.celery_mode else {}
