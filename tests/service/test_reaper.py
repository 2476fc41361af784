"""Recovery without waiting for the broker's visibility timeout: the reaper re-sends the pending stage of a
job whose lease expired (a lost task), and fails a job no worker will ever serve with a clear reason."""

from __future__ import annotations

import time

import pytest
import redis
from fastapi.testclient import TestClient

from services.common.jobs import RedisJobStore
from services.common.settings import Settings
from services.gateway.app import create_app
from tests.service.conftest import LIMITS

pytestmark = [pytest.mark.integration, pytest.mark.slow]
BODY = {
    "scene": {"task": "pound", "seed": 2},
    "options": {"reconstructor": "oracle", "plan": False, "n_views": 2},
}


def _gateway(env: dict, **kw) -> TestClient:
    s = Settings(
        broker_url=env["GROW2_BROKER_URL"], artifacts_dir=env["GROW2_ARTIFACTS_DIR"], **{**LIMITS, **kw}
    )
    return TestClient(create_app(s))


def _wait(client, job_id, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ("succeeded", "failed", "cancelled"):
            return job
        time.sleep(0.2)
    raise TimeoutError(job)


def _events(client, job_id):
    import json

    return [
        json.loads(x[6:])
        for x in client.get(f"/v1/jobs/{job_id}/events").text.splitlines()
        if x.startswith("data: ")
    ]


def test_a_killed_workers_task_is_re_sent_when_its_lease_expires(service_env, workers):
    """SIGKILL the grounder worker during ``register``: the reaper re-sends it after one lease (3 s here).

    The broker's own redelivery (the visibility timeout) is set to 900 s, far beyond the test's waits, so a job
    that succeeds was recovered by the reaper and by nothing else, however loaded the machine is (a wall-clock
    bound here once failed CI on a busy runner: 46 s against 45)."""
    env = {**service_env, "GROW2_LEASE": "3", "GROW2_VISIBILITY_TIMEOUT": "900"}
    workers.env = env
    workers.start("reasoner,segmenter,simulator,reconstructor,planner", "a")
    victim = workers.start("grounder", "victim")
    workers.wait_ready(["simulator", "grounder"])
    client = _gateway(env, lease=3.0, reaper_interval=0.5, max_resends=3, visibility_timeout=900)
    try:
        # The classical reconstructor and 32 views make ``register`` last long enough to be interrupted.
        body = {"scene": BODY["scene"], "options": {"plan": False, "n_views": 32}}
        job_id = client.post("/v1/jobs", json=body).json()["id"]
        store = RedisJobStore(env["GROW2_BROKER_URL"])  # the SSE route would only return at the end
        deadline = time.time() + 120
        while not any(
            e["type"] == "stage_start" and e.get("stage") == "register" for e in store.events(job_id)
        ):
            assert time.time() < deadline, "register never started"
            time.sleep(0.02)
        workers.kill(victim)
        t_kill = time.time()
        workers.start("grounder", "replacement")
        job = _wait(client, job_id, 300)
    finally:
        client.app.state.gateway.close()
    assert job["status"] == "succeeded", job["error"]
    assert time.time() - t_kill < 900  # so not the broker's redelivery
    r = redis.Redis.from_url(env["GROW2_BROKER_URL"])
    assert int(r.hget(f"grow2:job:{job_id}", "resends") or 0) >= 1
    finals = [e for e in _events(client, job_id) if e["type"] == "job" and e.get("status") == "succeeded"]
    assert len(finals) == 1


def test_a_job_no_worker_serves_fails_with_a_reason_within_the_leases(service_env):
    client = _gateway(service_env, lease=1.0, reaper_interval=0.3, max_resends=1)
    t0 = time.time()
    job_id = client.post("/v1/jobs", json=BODY).json()["id"]
    try:
        job = _wait(client, job_id, 60)
    finally:
        client.app.state.gateway.close()
    assert job["status"] == "failed" and "no live worker for queue 'simulator'" in job["error"], job
    # One lease (1 s) and a reaper round or two; the bound is loose for loaded CI runners, and still far
    # below the visibility timeout (60 s) after which the broker alone would have redelivered.
    assert time.time() - t0 < 30
