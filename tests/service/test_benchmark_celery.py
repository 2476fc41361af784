"""POST /v1/benchmarks through real Redis and real worker processes: episodes are jobs on the simulator
queue; SIGKILL the simulator worker mid-episode and start another: the benchmark ends with every episode
recorded exactly once, and the episodes that had ended before the kill keep their records."""

from __future__ import annotations

import time

import pytest
from fastapi.testclient import TestClient

pytest.importorskip("sapien")

from services.common.settings import Settings
from services.gateway.app import create_app
from tests.service.conftest import LIMITS

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def test_a_benchmark_survives_a_killed_simulator_worker(service_env, workers):
    env = {**service_env, "GROW2_LEASE": "4"}
    workers.env = env
    victim = workers.start("simulator", "sim")
    workers.wait_ready(["simulator"])
    s = Settings(
        broker_url=env["GROW2_BROKER_URL"],
        artifacts_dir=env["GROW2_ARTIFACTS_DIR"],
        **LIMITS,
        lease=4.0,
        reaper_interval=0.5,
        max_resends=5,
        benchmark_interval=0.3,
        benchmark_window=1,
    )
    with TestClient(create_app(s)) as client:
        r = client.post("/v1/benchmarks", json={"methods": ["oracle"], "tasks": ["pound"], "scenes": 3})
        assert r.status_code == 202, r.text
        bid = r.json()["id"]
        deadline = time.time() + 180
        while time.time() < deadline:  # kill while the second episode runs
            b = client.get(f"/v1/benchmarks/{bid}").json()
            if b["done"] >= 1 and b["running"] >= 1:
                break
            time.sleep(0.1)
        before = {e["item"]: e for e in b["episodes"] if e["status"] == "ended"}
        assert before, b
        workers.kill(victim)
        workers.start("simulator", "sim2")
        deadline = time.time() + 240
        while time.time() < deadline:
            b = client.get(f"/v1/benchmarks/{bid}").json()
            if b["status"] != "running" and b["status"] != "queued":
                break
            time.sleep(0.3)
        assert b["status"] == "succeeded", b
        assert b["done"] == b["total"] == 3
        for item, e in before.items():  # a finished episode is neither lost nor re-run
            now = next(x for x in b["episodes"] if x["item"] == item)
            assert now["job_id"] == e["job_id"] and now["success"] == e["success"]
        ends = [
            ev
            for ev in client.app.state.gateway.store.events(bid)
            if ev["type"] == "stage_end" and ev["stage"] == "episode"
        ]
        assert len(ends) == 3 and len({ev["item"] for ev in ends}) == 3
        assert b["summary"]["methods"]["oracle"]["pound"]["success"] == 1.0
