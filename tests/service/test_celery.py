"""The service through real Redis and real worker processes: the same answer as embedded mode, a worker
SIGKILLed mid-job, and no duplicated stage."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy.spatial import cKDTree

from services.common.artifacts import ArtifactStore
from services.common.schemas import GroundRequest
from services.common.settings import Settings
from services.pipeline.runner import context_for, run_embedded
from tests.service.conftest import gateway_for

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ALL = "reasoner,segmenter,reconstructor,grounder,planner,simulator"
QUEUES = ALL.split(",")
BODY = {
    "scene": {"task": "pound", "seed": 2, "occlusion": 0.3},
    "options": {"reconstructor": "oracle", "plan": False, "n_views": 4},
}


def _wait(client: TestClient, job_id: str, timeout: float) -> dict:
    deadline = time.time() + timeout
    while time.time() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ("succeeded", "failed", "cancelled"):
            return job
        time.sleep(0.2)
    raise TimeoutError(f"job {job_id} still {job['status']} at {job['stage']}")


def _embedded(env: dict) -> dict:
    ctx = context_for(Settings(broker_url=None, artifacts_dir=env["GROW2_ARTIFACTS_DIR"]))
    job = run_embedded(ctx, GroundRequest(**BODY).record())
    assert job["status"] == "succeeded", job["error"]
    return job["result"]


def test_full_job_through_workers_equals_embedded(service_env, workers):
    workers.start("reasoner,segmenter,simulator", "a")
    workers.start("reconstructor,grounder,planner", "b")
    workers.wait_ready(QUEUES)
    client = gateway_for(service_env)
    ready = client.get("/readyz").json()
    assert ready["ready"] and ready["mode"] == "celery" and all(ready["workers"][q] >= 1 for q in QUEUES)
    r = client.post("/v1/jobs", json=BODY)
    assert r.status_code == 202 and r.headers["location"].endswith(r.json()["id"])
    job = _wait(client, r.json()["id"], 240)
    assert job["status"] == "succeeded", job["error"]
    res = job["result"]
    emb = _embedded(service_env)

    # The same choices; the attempts' measures (region extents at 0.1 mm) follow the geometry's tolerance.
    def choice(sel: dict) -> tuple:
        tried = [(a["tool"], a["outcome"], a.get("code")) for a in sel["attempts"]]
        return {k: v for k, v in sel.items() if k != "attempts"}, tried

    assert choice(res["selection"]) == choice(emb["selection"])
    assert set(res["regions"]) == set(emb["regions"]) == {"tool_grasp", "tool_function", "target_function"}
    store = ArtifactStore(service_env["GROW2_ARTIFACTS_DIR"])
    # Same geometry to 0.1 mm, what a surface point is good for (the views are 640×480 renders of a
    # ~20 cm object: ~0.5 mm per pixel). Not bit-identical: open3d's ICP sums its normal equations over
    # OpenMP threads in a schedule-dependent order, so the registered pose differs between two processes by
    # 1e-8 m on an idle machine and by several µm on a loaded one (CI saw 7 µm); a ray grazing an edge can
    # then pick the neighbouring triangle or miss, so a few of ~10^5 points may come and go.
    for k, reg in res["regions"].items():
        assert abs(reg["points"] - emb["regions"][k]["points"]) <= max(5, 0.001 * reg["points"])
        np.testing.assert_allclose(reg["centroid_world"], emb["regions"][k]["centroid_world"], atol=1e-4)
        a = store.get_arrays(reg["artifacts"]["data"])
        b = store.get_arrays(emb["regions"][k]["artifacts"]["data"])
        assert set(a) == set(b)
        for name in ("points", "points_world"):
            # Every point of one run lies within 0.1 mm of a point of the other (both ways).
            for p, q in ((a[name], b[name]), (b[name], a[name])):
                d, _ = cKDTree(q).query(p, distance_upper_bound=1e-3)
                assert np.quantile(d, 0.999) < 1e-4, (
                    f"{k}.{name}: 99.9 % of points within {np.quantile(d, 0.999)}"
                )
    # Artifacts download with their media types.
    ply = client.get(f"/v1/artifacts/{res['regions']['tool_grasp']['artifacts']['ply_world']}")
    assert ply.status_code == 200 and ply.content.startswith(b"ply\n")
    glb = client.get(f"/v1/artifacts/{res['meshes']['tool']['glb']}")
    assert glb.headers["content-type"] == "model/gltf-binary" and glb.content[:4] == b"glTF"
    # Events: one start and one end per (stage, item), then exactly one final event.
    evs = client.get(f"/v1/jobs/{job['id']}/events").text
    assert evs.count("event: job") == 2 and '"status":"succeeded"' in evs
    # Inline continuation: worker "a" consumes simulator, reasoner and segmenter, so observe runs enumerate,
    # segment_objects, the list_parts fan-out (a is the only reasoner worker) and select itself: none of them
    # arrives through the broker. With one worker per queue a fan-out elsewhere is one task for all its
    # items (item "*"), never a chord and its join.
    log_a = (workers.logdir / "worker-a-0.log").read_text()
    log_b = (workers.logdir / "worker-b-1.log").read_text()
    assert "grow2.stage.observe[" in log_a and "grow2.stage.reconstruct[" in log_b
    for inline in ("enumerate", "segment_objects", "list_parts", "select"):
        assert f"grow2.stage.{inline}[" not in log_a, inline
    assert "grow2.join[" not in log_a + log_b
    metrics = client.get("/metrics").text
    assert (
        'grow2_stage_seconds_count{stage="fuse"}' in metrics
        and 'grow2_queue_depth{queue="grounder"}' in metrics
    )


def _events(client: TestClient, job_id: str) -> list[dict]:
    import json

    out = []
    for line in client.get(f"/v1/jobs/{job_id}/events").text.splitlines():
        if line.startswith("data: "):
            out.append(json.loads(line[6:]))
    return out


def test_worker_killed_mid_job_then_replaced(service_env, workers):
    """SIGKILL the grounder worker while it runs `register`: a new worker gets the redelivered task, the job
    succeeds once, and every (stage, item) ends exactly once."""
    workers.start("reasoner,segmenter,simulator,reconstructor,planner", "a")
    victim = workers.start("grounder", "victim")
    workers.wait_ready(QUEUES)
    client = gateway_for(service_env)
    body = {**BODY, "options": {**BODY["options"], "n_views": 8}}
    job_id = client.post("/v1/jobs", json=body).json()["id"]
    from services.common.jobs import RedisJobStore

    store = RedisJobStore(service_env["GROW2_BROKER_URL"])  # the SSE route would only return at the end
    deadline = time.time() + 180
    while time.time() < deadline:
        if any(e["type"] == "stage_start" and e.get("stage") == "register" for e in store.events(job_id)):
            break
        time.sleep(0.02)
    else:
        raise TimeoutError("register never started")
    workers.kill(victim)
    workers.start("grounder", "replacement")
    job = _wait(client, job_id, 240)
    assert job["status"] == "succeeded", job["error"]
    evs = _events(client, job_id)
    ends = [(e["stage"], e.get("item")) for e in evs if e["type"] == "stage_end"]
    assert len(ends) == len(set(ends)), "a stage output was stored twice"
    assert {("register", "tool"), ("register", "target"), ("fuse", "tool_grasp")} <= set(ends)
    assert sum(e["type"] == "job" and e.get("status") == "succeeded" for e in evs) == 1


def test_the_closed_loop_through_workers(service_env, workers):
    """A choice that fails its check goes back to the reasoner worker as attempt 2 (tasks carry their
    attempt), and the job ends as the embedded one does."""
    workers.start("reasoner,segmenter,simulator", "a")
    workers.start("reconstructor,grounder,planner", "b")
    workers.wait_ready(QUEUES)
    client = gateway_for(service_env)
    # Every fused point kept (region_voxel 0): cut seed 3016, whose knife fails its feasibility check (as in
    # tests/pipeline/test_closed_loop.py).
    opts = {"reconstructor": "oracle", "attempts": 3, "region_voxel": 0.0}
    body = {"scene": {"task": "cut", "seed": 3016}, "options": opts}
    r = client.post("/v1/jobs", json=body)
    job = _wait(client, r.json()["id"], 300)
    assert job["status"] == "succeeded", job["error"]
    res = job["result"]
    attempts = res["selection"]["attempts"]
    tried = [(a["tool"], a["outcome"]) for a in attempts]
    assert len(tried) >= 2 and tried[0] == ("knife", "failed")
    assert all(a["reason"] for a in attempts if a["outcome"] == "failed")
    assert "select@2" in res["timings"] and "feasibility@2" in res["timings"]
    ctx = context_for(Settings(broker_url=None, artifacts_dir=service_env["GROW2_ARTIFACTS_DIR"]))
    emb = run_embedded(ctx, GroundRequest(**body).record())["result"]
    # The same choices in the same order. Whether a later choice plans can differ between the two runs: the
    # motion planner's budgets are wall-clock (RRT-Connect per query, the resampling timeout), and three
    # worker processes on two cores get less of it than one embedded process.
    assert [a["tool"] for a in emb["selection"]["attempts"]][:2] == [t for t, _ in tried][:2]
