"""The Redis job store, shared by the gateway and every worker; each transition that must happen once is
one Lua script."""

from __future__ import annotations

import asyncio
import json
import weakref
from collections import defaultdict
from typing import Any

from services.common.jobs.base import (
    FINAL,
    RawJSON,
    _event,
    _key,
    _now,
    _StallRule,
    artifact_ids,
    artifact_ids_in,
    result_json,
)

_STAGE_END = """
if redis.call('HSETNX', KEYS[2], ARGV[1], ARGV[2]) == 0 then return 0 end
redis.call('HSET', KEYS[1], 'updated', ARGV[3])
redis.call('RPUSH', KEYS[3], ARGV[4])
redis.call('HINCRBYFLOAT', KEYS[4], ARGV[5], ARGV[6])
redis.call('HINCRBY', KEYS[5], ARGV[5], 1)
return 1
"""

_STAGE_START = """
local s = redis.call('HGET', KEYS[1], 'status')
if (not s) or s == 'succeeded' or s == 'failed' or s == 'cancelled' then return 0 end
redis.call('HSET', KEYS[1], 'status', 'running', 'stage', ARGV[1], 'updated', ARGV[2])
redis.call('RPUSH', KEYS[2], ARGV[3])
return 1
"""

_FINISH = """
local s = redis.call('HGET', KEYS[1], 'status')
if (not s) or s == 'succeeded' or s == 'failed' or s == 'cancelled' then return 0 end
redis.call('HSET', KEYS[1], 'status', ARGV[1], 'result', ARGV[2], 'error', ARGV[3], 'updated', ARGV[4],
           'finished', ARGV[4])
redis.call('SREM', KEYS[2], ARGV[5])
redis.call('RPUSH', KEYS[3], ARGV[6])
redis.call('HINCRBY', KEYS[4], ARGV[1], 1)
redis.call('EXPIRE', KEYS[1], ARGV[7])
redis.call('EXPIRE', KEYS[3], ARGV[7])
redis.call('EXPIRE', KEYS[5], ARGV[7])
redis.call('RPUSH', KEYS[6], '1')
redis.call('EXPIRE', KEYS[6], ARGV[7])
return 1
"""


class RedisJobStore(_StallRule):
    """Keys under ``grow2:``; job hash ``job:{id}``, outputs ``job:{id}:out``, events ``job:{id}:ev``, the
    set of unfinished jobs ``active``. ``stall_after``: see ``_StallRule`` (None: never)."""

    P = "grow2:"

    def __init__(self, url: str, ttl: float = 7 * 86400.0, stall_after: float | None = None) -> None:
        import redis

        self.stall_after = stall_after
        self.r = redis.Redis.from_url(url, socket_timeout=10, socket_connect_timeout=5)
        self._url = url
        self._aio: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # event loop → asyncio client
        self.ttl = int(ttl)
        self._end = self.r.register_script(_STAGE_END)
        self._start = self.r.register_script(_STAGE_START)
        self._finish = self.r.register_script(_FINISH)

    def _k(self, job_id: str, suffix: str = "") -> str:
        return f"{self.P}job:{job_id}{suffix}"

    def ping(self) -> bool:
        try:
            return bool(self.r.ping())
        except Exception:
            return False

    def create(self, job_id: str, request: dict, meta: dict | None = None) -> None:
        t = _now()
        fields = {
            "id": job_id,
            "status": "queued",
            "created": t,
            "updated": t,
            "request": json.dumps(request),
        }
        fields.update({k: json.dumps(v) for k, v in (meta or {}).items()})
        p = self.r.pipeline()
        p.hset(self._k(job_id), mapping=fields)
        p.rpush(self._k(job_id, ":ev"), json.dumps(_event("job", status="queued")))
        p.sadd(f"{self.P}active", job_id)
        for s in ("", ":ev"):
            p.expire(self._k(job_id, s), self.ttl)
        p.execute()
        self.reference_artifacts(artifact_ids(request), t + self.ttl)  # the uploads it reads

    def get(self, job_id: str, raw_result: bool = False) -> dict | None:
        j = self._get(job_id, raw_result)
        if j is not None and self._stalled(j):
            self._fail_stalled(job_id)
            j = self._get(job_id, raw_result)
        return j

    def _get(self, job_id: str, raw_result: bool = False) -> dict | None:
        raw = self.r.hgetall(self._k(job_id))
        if not raw:
            return None
        d = {k.decode(): v.decode() for k, v in raw.items() if k != b"request"}
        out: dict[str, Any] = {
            "id": d["id"],
            "status": d["status"],
            "stage": d.get("stage") or None,
            "created": float(d["created"]),
            "updated": float(d["updated"]),
            "error": d.get("error") or None,
            "result": None
            if not d.get("result")
            else RawJSON(d["result"])
            if raw_result
            else json.loads(d["result"]),
        }
        if "finished" in d:
            out["finished"] = float(d["finished"])
        for k in ("batch", "key"):
            if k in d:
                out[k] = json.loads(d[k])
        return out

    def request(self, job_id: str) -> dict:
        raw = self.r.hget(self._k(job_id), "request")
        if raw is None:
            raise KeyError(job_id)
        return json.loads(raw)

    def outputs(self, job_id: str) -> dict[str, Any]:
        return {k.decode(): json.loads(v) for k, v in self.r.hgetall(self._k(job_id, ":out")).items()}

    def touch(self, job_id: str) -> None:
        """Renew the job's progress lease (``updated``) while a stage runs."""
        if self.r.hget(self._k(job_id), "status") in (b"queued", b"running"):
            self.r.hset(self._k(job_id), "updated", _now())

    def add_resend(self, job_id: str) -> int:
        """Count one re-send of a job's pending stage by the reaper; returns the count so far."""
        return int(self.r.hincrby(self._k(job_id), "resends", 1))

    def active_ids(self) -> list[str]:
        return [i.decode() for i in self.r.smembers(f"{self.P}active")]

    def try_lock(self, name: str, ttl: float) -> bool:
        """A short lock shared by every process (one reaper round at a time across gateways)."""
        return bool(self.r.set(f"{self.P}lock:{name}", "1", nx=True, ex=max(1, int(ttl))))

    def unlock(self, name: str) -> None:
        """Release ``try_lock``'s lock once the round is done (the TTL only covers a holder that died)."""
        self.r.delete(f"{self.P}lock:{name}")

    def stage_start(self, job_id: str, stage: str, item: str | None) -> bool:
        ev = json.dumps(_event("stage_start", stage=stage, item=item))
        return bool(self._start(keys=[self._k(job_id), self._k(job_id, ":ev")], args=[stage, _now(), ev]))

    def stage_end(self, job_id: str, stage: str, item: str | None, output: Any, seconds: float) -> bool:
        ev = json.dumps(_event("stage_end", stage=stage, item=item, seconds=seconds))
        keys = [
            self._k(job_id),
            self._k(job_id, ":out"),
            self._k(job_id, ":ev"),
            f"{self.P}metrics:stage_sum",
            f"{self.P}metrics:stage_count",
        ]
        args = [_key(stage, item), json.dumps(output), _now(), ev, stage, seconds]
        first = bool(self._end(keys=keys, args=args))
        if first:
            self.r.expire(self._k(job_id, ":out"), self.ttl)
        return first

    def finish(self, job_id: str, status: str, result: dict | None = None, error: str | None = None) -> bool:
        assert status in FINAL
        ev = json.dumps(_event("job", status=status, error=error))
        keys = [
            self._k(job_id),
            f"{self.P}active",
            self._k(job_id, ":ev"),
            f"{self.P}metrics:outcomes",
            self._k(job_id, ":out"),
            self._k(job_id, ":done"),
        ]
        text = result_json(result) if result is not None else ""
        args = [
            status,
            text,
            error or "",
            _now(),
            job_id,
            ev,
            self.ttl,
        ]
        first = bool(self._finish(keys=keys, args=args))
        if first:
            # Artifact ids straight from the stored texts (the result, outputs and request are JSON already).
            produced = artifact_ids_in(text)
            if produced:  # the result's artifacts belong to the job's key
                owner = self.r.hget(self._k(job_id), "key")
                if owner is not None:
                    self.own_artifacts(json.loads(owner), produced)
            # every artifact the job read or wrote lives as long as its record (then the sweeper removes it,
            # unless a later job referenced it too)
            used = produced | artifact_ids_in(
                " ".join(v.decode() for v in self.r.hvals(self._k(job_id, ":out")))
            )
            raw = self.r.hget(self._k(job_id), "request")
            if raw is not None:
                used |= artifact_ids_in(raw.decode())
            self.reference_artifacts(used, _now() + self.ttl)
        return first

    def reference_artifacts(self, ids, until: float) -> None:
        """Keep artifacts at least until ``until`` (Unix s): the latest expiry of a job record using each."""
        ids = list(ids)
        if ids:
            self.r.zadd(f"{self.P}artref", dict.fromkeys(ids, until), gt=True)

    def expired_artifacts(self, now: float, limit: int = 1000) -> list[str]:
        """Artifacts whose every referencing job record has expired by ``now``."""
        raw = self.r.zrangebyscore(f"{self.P}artref", "-inf", now, start=0, num=limit)
        return [i.decode() for i in raw]

    def forget_artifacts(self, ids) -> None:
        ids = list(ids)
        if ids:
            self.r.zrem(f"{self.P}artref", *ids)

    async def await_final(self, job_id: str, timeout: float) -> None:
        """BLPOP on the job's ``:done`` list (pushed once by the final write), then push the token back for
        any other waiter."""
        if timeout <= 0:
            return
        loop = asyncio.get_running_loop()
        aio = self._aio.get(loop)
        if aio is None:  # one client per event loop (a test client may run several loops)
            import redis.asyncio

            aio = self._aio[loop] = redis.asyncio.Redis.from_url(self._url, socket_connect_timeout=5)
        key = self._k(job_id, ":done")
        if await aio.blpop([key], timeout=max(timeout, 0.01)) is not None:
            await aio.rpush(key, "1")

    def events(self, job_id: str, after: int = 0) -> list[dict]:
        raw = self.r.lrange(self._k(job_id, ":ev"), after, -1)
        return [{"seq": after + i + 1, **json.loads(e)} for i, e in enumerate(raw)]

    def active_count(self) -> int:
        """Unfinished jobs. Applies the stall rule to each, and drops ids whose records have expired (a job
        that never ended must not hold a slot forever)."""
        ids = [i.decode() for i in self.r.smembers(f"{self.P}active")]
        if not ids:
            return 0
        p = self.r.pipeline()
        for i in ids:
            p.hmget(self._k(i), "status", "updated")
        n = 0
        for i, (status, updated) in zip(ids, p.execute(), strict=True):
            if status is None:
                self.r.srem(f"{self.P}active", i)
            elif self._stalled({"status": status.decode(), "updated": updated}):
                self._fail_stalled(i)
            elif status.decode() not in FINAL:
                n += 1
        return n

    def create_batch(
        self, batch_id: str, job_ids: list[str], errors: dict[int, str], key: str | None = None
    ) -> None:
        rec = {"id": batch_id, "created": _now(), "jobs": job_ids, "errors": errors, "key": key}
        self.r.set(f"{self.P}batch:{batch_id}", json.dumps(rec), ex=self.ttl)

    def own_artifacts(self, key: str, ids) -> None:
        ids = list(ids)
        if ids:
            k = f"{self.P}owned:{key}"
            p = self.r.pipeline()
            p.sadd(k, *ids)
            p.expire(k, self.ttl)
            p.execute()

    def owns_artifact(self, key: str, artifact_id: str) -> bool:
        return bool(self.r.sismember(f"{self.P}owned:{key}", artifact_id))

    def get_batch(self, batch_id: str) -> dict | None:
        raw = self.r.get(f"{self.P}batch:{batch_id}")
        if raw is None:
            return None
        rec = json.loads(raw)
        rec["errors"] = {int(k): v for k, v in rec["errors"].items()}
        return rec

    def heartbeat(self, queue: str, worker: str, info: dict, ttl: float) -> None:
        self.r.set(f"{self.P}worker:{queue}:{worker}", json.dumps({"worker": worker, **info}), ex=int(ttl))

    def workers(self) -> dict[str, list[dict]]:
        out: dict[str, list[dict]] = defaultdict(list)
        keys = list(self.r.scan_iter(f"{self.P}worker:*", count=500))
        for k, v in zip(keys, self.r.mget(keys) if keys else [], strict=True):
            if v is not None:
                out[k.decode().split(":")[2]].append(json.loads(v))
        return dict(out)

    def hit_rate_limit(self, key: str, limit: int, n: int = 1) -> float | None:
        """Count ``n`` submissions in this minute's window; when that would exceed ``limit``, count none
        and return the seconds until the window ends."""
        window = int(_now() // 60)
        k = f"{self.P}rate:{key}:{window}"
        if int(self.r.get(k) or 0) + n > limit:
            return 60.0 - _now() % 60
        p = self.r.pipeline()
        p.incrby(k, n)
        p.expire(k, 120)
        p.execute()
        return None

    def metrics(self) -> dict:
        p = self.r.pipeline()
        for name in ("stage_sum", "stage_count", "outcomes"):
            p.hgetall(f"{self.P}metrics:{name}")
        p.scard(f"{self.P}active")
        s, c, o, active = p.execute()

        def dec(h: dict, t: type) -> dict:
            return {k.decode(): t(v) for k, v in h.items()}

        return {
            "stage_sum": dec(s, float),
            "stage_count": dec(c, int),
            "outcomes": dec(o, int),
            "active": int(active),
        }

    def queue_depths(self, queues: list[str]) -> dict[str, int]:
        """Messages waiting in each Celery queue (the Redis transport keeps a list per queue)."""
        p = self.r.pipeline()
        for q in queues:
            p.llen(q)
        return dict(zip(queues, (int(n) for n in p.execute()), strict=True))
