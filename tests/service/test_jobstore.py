"""The job store's final-write wake-up, on real Redis and in memory: a waiter returns when the job ends,
not after polling, and a waiter on a job that never ends returns at its timeout."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from services.common.jobs import MemoryJobStore, RedisJobStore
from tests.service.conftest import REDIS


@pytest.mark.integration
@pytest.mark.parametrize("kind", ["memory", "redis"])
def test_await_final_wakes_on_the_final_write_and_times_out_otherwise(service_env, kind):
    store = MemoryJobStore() if kind == "memory" else RedisJobStore(REDIS)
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
