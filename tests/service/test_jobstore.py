"""The job store's final-write wake-up, on real Redis and in memory: a waiter returns when the job ends,
not after polling, and a waiter on a job that never ends returns at its timeout."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from services.common.jobs import MemoryJobStore, RedisJobStore


@pytest.mark.integration
@pytest.mark.parametrize("kind", ["memory", "redis"])
def test_await_final_wakes_on_the_final_write_and_times_out_otherwise(service_env, kind):
    store = MemoryJobStore() if kind == "memory" else RedisJobStore(service_env["GROW2_BROKER_URL"])
    store.create("a", {"x": 1})
    store.create("b", {"x": 2})

    async def scenario() -> tuple[float, float, float]:
        t0 = time.monotonic()
        threading.Timer(0.3, lambda: store.finish("a", "succeeded", result={"ok": True})).start()
        # Two waiters on the same job: both wake (the Redis token is pushed back for the other).
        await asyncio.gather(store.await_final("a", 10.0), store.await_final("a", 10.0))
        woke = time.monotonic() - t0
        t1 = time.monotonic()
        await store.await_final("a", 10.0)  # already final: returns at once
        again = time.monotonic() - t1
        t2 = time.monotonic()
        await store.await_final("b", 0.4)  # never finishes: returns at its timeout
        timed_out = time.monotonic() - t2
        return woke, again, timed_out

    woke, again, timed_out = asyncio.run(scenario())
    assert 0.25 <= woke < 5.0  # woken by the final write, long before the 10 s timeout
    assert again < 1.0
    assert 0.35 <= timed_out < 5.0
    assert store.get("a")["status"] == "succeeded" and store.get("b")["status"] == "queued"


@pytest.mark.integration
@pytest.mark.parametrize("kind", ["memory", "redis"])
def test_the_stall_rule_applies_on_every_read_path(service_env, kind):
    """A job with no progress for ``stall_after`` s is failed by the first read that sees it — a job read or
    the admission count — exactly once; a job that progresses is not."""
    url = service_env["GROW2_BROKER_URL"]
    store = MemoryJobStore(stall_after=0.3) if kind == "memory" else RedisJobStore(url, stall_after=0.3)
    for j in ("seen-by-get", "seen-by-count", "alive"):
        store.create(j, {})
    assert store.active_count() == 3
    time.sleep(0.45)
    store.stage_start("alive", "enumerate", None)
    job = store.get("seen-by-get")
    assert job["status"] == "failed" and "no progress for 0 s" in job["error"]
    assert store.active_count() == 1  # "seen-by-count" failed by the count itself; "alive" progressed
    job = store.get("seen-by-count")
    assert job["status"] == "failed" and "lost worker" in job["error"]
    finals = [e for e in store.events("seen-by-count") if e["type"] == "job" and e["status"] == "failed"]
    assert len(finals) == 1
    assert store.get("alive")["status"] == "running"


@pytest.mark.integration
def test_an_expired_job_record_frees_its_active_slot(service_env):
    import redis

    url = service_env["GROW2_BROKER_URL"]
    store = RedisJobStore(url)
    store.create("gone", {})
    store.create("kept", {})
    redis.Redis.from_url(url).delete(store._k("gone"))  # what the TTL does to a job that never ended
    assert store.active_count() == 1
    assert not redis.Redis.from_url(url).sismember(f"{store.P}active", "gone")


@pytest.mark.integration
def test_a_jobs_artifacts_go_with_its_record_unless_a_live_job_uses_them(service_env, tmp_path):
    """Job A (record TTL 1 s) read upload U and wrote R; job B (TTL 100 s) reads R; X belongs to no job.
    Once A's record expires the sweep removes U only: R is held by B, X is left to the age rule, and a
    fresh artifact of an expired job survives within the grace period."""
    from services.common.artifacts import ArtifactStore, remove_expired_job_artifacts

    url = service_env["GROW2_BROKER_URL"]
    art = ArtifactStore(tmp_path / "art")
    u, r, x, fresh = (art.put(s.encode()) for s in ("upload", "result", "orphan", "fresh"))
    short, long = RedisJobStore(url, ttl=1), RedisJobStore(url, ttl=100)
    short.create("A", {"observation": {"rgb": u}})
    short.stage_end("A", "segment_objects", None, {"masks": fresh}, 0.1)
    short.finish("A", "succeeded", result={"mesh": r})
    long.create("B", {"observation": {"mesh": r}})
    assert remove_expired_job_artifacts(long, art, grace=0) == 0  # A's record still lives
    time.sleep(1.2)
    assert short.get("A") is None  # the record expired
    now = time.time()
    import os

    os.utime(art.path(fresh), (now, now))  # written just now: a running job may be using it
    assert remove_expired_job_artifacts(long, art, now=now, grace=0.5) == 1
    assert not art.exists(u) and art.exists(r) and art.exists(x) and art.exists(fresh)
    assert remove_expired_job_artifacts(long, art, now=now + 1, grace=0.5) == 0  # forgotten, not retried
    assert art.exists(fresh)


@pytest.mark.integration
@pytest.mark.parametrize("kind", ["memory", "redis"])
def test_a_result_is_passed_on_as_stored_and_must_be_strict_json(service_env, kind):
    import json

    from services.common.jobs import RawJSON
    from services.gateway.routes import job_out, job_response

    store = MemoryJobStore() if kind == "memory" else RedisJobStore(service_env["GROW2_BROKER_URL"])
    result = {"regions": {"a": {"sample_world": [[0.1, -2e-7, 3.0]] * 50}}, "name": "tête", "n": None}
    store.create("r", {"x": 1})
    assert store.finish("r", "succeeded", result=result)
    raw = store.get("r", raw_result=True)
    # Redis hands back the stored text untouched; memory keeps the dict. Either way the response is the
    # model's JSON of the job: what parsing and re-encoding would give.
    assert isinstance(raw["result"], RawJSON) == (kind == "redis")
    body = json.loads(job_response(raw).body)
    assert body == job_out(store.get("r")).model_dump(mode="json") and body["result"] == result
    assert json.loads(job_response(store.get("r")).body) == body
    # A NaN is not JSON a client can parse: the final write refuses it and the job is not ended by it.
    store.create("nan", {"x": 1})
    with pytest.raises(ValueError):
        store.finish("nan", "succeeded", result={"x": float("nan")})
    assert store.get("nan")["status"] == "queued"
