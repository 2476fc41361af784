"""Redis stopped and restarted (own server with AOF, free port) while jobs run: every job ends, and ends
well — the jobs and their queued tasks come back from the AOF and a task that could not publish its
continuation is re-sent by the reaper — with exactly one final event each."""

from __future__ import annotations

import shutil
import subprocess
import time

import pytest

from tests.redis_server import free_port, start_redis
from tests.service.conftest import Workers, gateway_for, service_env_for

pytestmark = [pytest.mark.integration, pytest.mark.slow]
BODY = {
    "scene": {"task": "pound", "seed": 2},
    "options": {"reconstructor": "oracle", "plan": False, "n_views": 4},
}


def _redis(port: int, d) -> subprocess.Popen:
    return start_redis(port, d, aof=True)


@pytest.mark.skipif(shutil.which("redis-server") is None, reason="needs the redis-server binary")
def test_jobs_end_when_redis_restarts(tmp_path):
    port = free_port()
    url = f"redis://127.0.0.1:{port}/0"
    server = _redis(port, tmp_path)
    env = service_env_for(url, tmp_path / "art")
    w = Workers(env, tmp_path)
    try:
        w.start("reasoner,segmenter,simulator", "a")
        w.start("reconstructor,grounder,planner", "b")
        w.wait_ready(["reasoner", "grounder", "simulator"])
        client = gateway_for(env, lease=10.0, reaper_interval=1.0)
        ids = [client.post("/v1/jobs", json=BODY).json()["id"] for _ in range(2)]
        time.sleep(2.0)  # jobs are mid-pipeline
        server.terminate()
        server.wait(10)
        time.sleep(2.0)
        server = _redis(port, tmp_path)  # AOF brings the jobs and queued tasks back
        deadline = time.time() + 240
        done = {}
        while time.time() < deadline and len(done) < len(ids):
            for i in ids:
                try:
                    j = client.get(f"/v1/jobs/{i}").json()
                except Exception:
                    continue
                if j["status"] in ("succeeded", "failed", "cancelled"):
                    done[i] = j
            time.sleep(0.5)
        assert len(done) == len(ids), "a job hung after the Redis restart"
        assert all(j["status"] == "succeeded" for j in done.values()), [j["error"] for j in done.values()]
        store = client.app.state.gateway.store
        for i in ids:
            finals = [
                e for e in store.events(i) if e["type"] == "job" and e["status"] in ("succeeded", "failed")
            ]
            assert len(finals) == 1, finals
    finally:
        w.stop_all()
        server.terminate()
        server.wait(10)
