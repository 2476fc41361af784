"""The in-memory job store (embedded mode: one process)."""

from __future__ import annotations

import asyncio
import json
import threading
from collections import defaultdict
from typing import Any

from services.common.jobs.base import FINAL, _event, _key, _now, _StallRule, artifact_ids, result_json


class MemoryJobStore(_StallRule):
    """Embedded mode: everything in this process, guarded by one lock. ``stall_after``: see ``_StallRule``
    (None: never)."""

    def __init__(self, stall_after: float | None = None) -> None:
        self.stall_after = stall_after
        self._lock = threading.Lock()
        self._jobs: dict[str, dict] = {}
        self._out: dict[str, dict[str, Any]] = defaultdict(dict)
        self._events: dict[str, list[dict]] = defaultdict(list)
        self._batches: dict[str, dict] = {}
        self._rate: dict[tuple[str, int], int] = defaultdict(int)
        self._stage_sum: dict[str, float] = defaultdict(float)
        self._stage_count: dict[str, int] = defaultdict(int)
        self._outcomes: dict[str, int] = defaultdict(int)
        self._owned: dict[str, set[str]] = defaultdict(set)
        self._waiters: dict[str, list[tuple[asyncio.AbstractEventLoop, asyncio.Future]]] = defaultdict(list)

    def ping(self) -> bool:
        return True

    def create(self, job_id: str, request: dict, meta: dict | None = None) -> None:
        with self._lock:
            t = _now()
            self._jobs[job_id] = {
                "id": job_id,
                "status": "queued",
                "stage": None,
                "created": t,
                "updated": t,
                "error": None,
                "result": None,
                "request": json.loads(json.dumps(request)),
                **(meta or {}),
            }
            self._events[job_id].append(_event("job", status="queued"))

    def _get(self, job_id: str) -> dict | None:
        with self._lock:
            j = self._jobs.get(job_id)
            return None if j is None else {k: v for k, v in j.items() if k != "request"}

    def get(self, job_id: str, raw_result: bool = False) -> dict | None:  # results are kept as dicts
        j = self._get(job_id)
        if j is not None and self._stalled(j):
            self._fail_stalled(job_id)
            j = self._get(job_id)
        return j

    def request(self, job_id: str) -> dict:
        with self._lock:
            return self._jobs[job_id]["request"]

    def outputs(self, job_id: str) -> dict[str, Any]:
        with self._lock:
            return json.loads(json.dumps(self._out[job_id]))

    def touch(self, job_id: str) -> None:
        with self._lock:
            j = self._jobs.get(job_id)
            if j is not None and j["status"] not in FINAL:
                j["updated"] = _now()

    def add_resend(self, job_id: str) -> int:
        with self._lock:
            j = self._jobs[job_id]
            j["resends"] = j.get("resends", 0) + 1
            return j["resends"]

    def active_ids(self) -> list[str]:
        with self._lock:
            return [i for i, j in self._jobs.items() if j["status"] not in FINAL]

    def try_lock(self, name: str, ttl: float) -> bool:
        return True

    def unlock(self, name: str) -> None:
        pass

    def stage_start(self, job_id: str, stage: str, item: str | None) -> bool:
        with self._lock:
            j = self._jobs.get(job_id)
            if j is None or j["status"] in FINAL:
                return False
            j.update(status="running", stage=stage, updated=_now())
            self._events[job_id].append(_event("stage_start", stage=stage, item=item))
            return True

    def stage_end(self, job_id: str, stage: str, item: str | None, output: Any, seconds: float) -> bool:
        key = _key(stage, item)
        with self._lock:
            if key in self._out[job_id]:
                return False
            self._out[job_id][key] = json.loads(json.dumps(output))
            self._jobs[job_id]["updated"] = _now()
            self._events[job_id].append(_event("stage_end", stage=stage, item=item, seconds=seconds))
            self._stage_sum[stage] += seconds
            self._stage_count[stage] += 1
            return True

    def finish(self, job_id: str, status: str, result: dict | None = None, error: str | None = None) -> bool:
        assert status in FINAL
        with self._lock:
            j = self._jobs.get(job_id)
            if j is None or j["status"] in FINAL:
                return False
            if result is not None:
                result_json(result)  # strict JSON, as the Redis store requires
            t = _now()
            j.update(status=status, result=result, error=error, updated=t, finished=t)
            self._events[job_id].append(_event("job", status=status, error=error))
            self._outcomes[status] += 1
            waiters = self._waiters.pop(job_id, [])
            if j.get("key") is not None:  # the result's artifacts belong to the job's key
                self._owned[j["key"]] |= artifact_ids(result)
        for loop, fut in waiters:
            loop.call_soon_threadsafe(lambda f=fut: f.done() or f.set_result(None))
        return True

    async def await_final(self, job_id: str, timeout: float) -> None:
        loop = asyncio.get_running_loop()
        fut = loop.create_future()
        with self._lock:
            j = self._jobs.get(job_id)
            if j is None or j["status"] in FINAL:
                return
            self._waiters[job_id].append((loop, fut))
        try:
            await asyncio.wait_for(fut, timeout)
        except TimeoutError:
            with self._lock:
                if (loop, fut) in self._waiters.get(job_id, []):
                    self._waiters[job_id].remove((loop, fut))

    def events(self, job_id: str, after: int = 0) -> list[dict]:
        with self._lock:
            return [{"seq": i + 1, **e} for i, e in enumerate(self._events[job_id]) if i + 1 > after]

    def active_count(self) -> int:
        with self._lock:
            live = [(jid, dict(j)) for jid, j in self._jobs.items() if j["status"] not in FINAL]
        n = 0
        for jid, j in live:
            if self._stalled(j):
                self._fail_stalled(jid)
            else:
                n += 1
        return n

    def create_batch(
        self, batch_id: str, job_ids: list[str], errors: dict[int, str], key: str | None = None
    ) -> None:
        with self._lock:
            self._batches[batch_id] = {
                "id": batch_id,
                "created": _now(),
                "jobs": job_ids,
                "errors": errors,
                "key": key,
            }

    def own_artifacts(self, key: str, ids) -> None:
        with self._lock:
            self._owned[key] |= set(ids)

    def reference_artifacts(self, ids, until: float) -> None:
        """Embedded job records live as long as the process, so nothing they use expires."""

    def expired_artifacts(self, now: float, limit: int = 1000) -> list[str]:
        return []

    def forget_artifacts(self, ids) -> None:
        pass

    def owns_artifact(self, key: str, artifact_id: str) -> bool:
        with self._lock:
            return artifact_id in self._owned.get(key, set())

    def get_batch(self, batch_id: str) -> dict | None:
        with self._lock:
            return self._batches.get(batch_id)

    def heartbeat(self, queue: str, worker: str, info: dict, ttl: float) -> None:  # pragma: no cover
        pass

    def workers(self) -> dict[str, list[dict]]:
        return {}

    def hit_rate_limit(self, key: str, limit: int, n: int = 1) -> float | None:
        window = int(_now() // 60)
        with self._lock:
            if self._rate[(key, window)] + n > limit:
                return 60.0 - _now() % 60
            self._rate[(key, window)] += n
            return None

    def metrics(self) -> dict:
        with self._lock:
            return {
                "stage_sum": dict(self._stage_sum),
                "stage_count": dict(self._stage_count),
                "outcomes": dict(self._outcomes),
                "active": sum(j["status"] not in FINAL for j in self._jobs.values()),
            }
