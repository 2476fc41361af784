"""POST /v1/benchmarks in embedded mode: episodes run as jobs, are collected as they end, the table says what
happened; bad requests are 422 naming the field before anything is queued; cancel stops it."""

from __future__ import annotations

import json
import time

import pytest
from fastapi.testclient import TestClient

pytest.importorskip("sapien")

from services.common.settings import Settings
from services.gateway.app import create_app

pytestmark = pytest.mark.slow


def _fewest() -> int:
    from collections import Counter

    from services.common.episodes import load_scene_set

    return min(Counter(s["task"] for s in load_scene_set()["scenes"]).values())


_FEWEST = min(_fewest(), 20)  # one more is refused: by the set, or by the limit of 20


def _client(tmp_path, **kw) -> TestClient:
    s = Settings(broker_url=None, artifacts_dir=tmp_path / "art", benchmark_interval=0.2, **kw)
    return TestClient(create_app(s))


def _wait(client, bid: str, timeout: float = 300) -> dict:
    deadline = time.time() + timeout
    while time.time() < deadline:
        b = client.get(f"/v1/benchmarks/{bid}").json()
        if b["status"] in ("succeeded", "failed", "cancelled"):
            return b
        time.sleep(0.3)
    raise AssertionError(f"benchmark {bid} did not end: {b}")


def test_a_benchmark_runs_its_episodes_as_jobs_and_reports_the_table(tmp_path):
    with _client(tmp_path) as client:
        body = {"methods": ["oracle", "random-tool"], "tasks": ["pound"], "scenes": 2}
        r = client.post("/v1/benchmarks", json=body)
        assert r.status_code == 202, r.text
        bid = r.json()["id"]
        assert r.headers["location"] == f"/v1/benchmarks/{bid}" and r.json()["total"] == 4
        b = _wait(client, bid)
        assert b["status"] == "succeeded", b["error"]
        assert b["done"] == 4 and all(e["status"] == "ended" and e["job_id"] for e in b["episodes"])
        s = b["summary"]
        assert s["methods"]["oracle"]["pound"] == {"success": 1.0, "std": 0.0, "n": 2}  # admitted scenes
        assert 0.0 <= s["methods"]["random-tool"]["average"] <= 1.0 and s["mode"] == "attached"
        assert "| oracle |" in s["table"] and "pound_min_depth" in s["thresholds"]
        # Each episode is a job of the benchmark's key with the episode record as its result.
        ep = b["episodes"][0]
        job = client.get(f"/v1/jobs/{ep['job_id']}").json()
        assert job["status"] == "succeeded" and job["result"]["success"] == ep["success"]
        png = ep["pictures"]["png"]  # the first scene of each method and task has key frames
        got = client.get(f"/v1/artifacts/{png}")
        assert got.status_code == 200 and got.content[:4] == b"\x89PNG"
        # SSE: one launch and one episode event per episode, then the final status.
        with client.stream("GET", f"/v1/benchmarks/{bid}/events") as st:
            frames = [json.loads(line[6:]) for line in st.iter_lines() if line.startswith("data: ")]
        ends = [f["item"] for f in frames if f["type"] == "stage_end" and f["stage"] == "episode"]
        assert sorted(ends) == sorted(e["item"] for e in b["episodes"])
        assert frames[-1]["type"] == "job" and frames[-1]["status"] == "succeeded"


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"methods": ["dance"]}, "methods"),
        ({"methods": ["oracle"], "tasks": ["stir"]}, "tasks"),
        ({"methods": ["oracle"], "scenes": 0}, "scenes"),
        ({"methods": ["oracle"], "scenes": 21}, "scenes"),
        ({"methods": ["oracle"], "tasks": ["all"], "scenes": _FEWEST + 1}, "scenes"),  # more than the set has
        ({"methods": ["oracle", "oracle"]}, "methods"),
        ({"methods": ["oracle"], "trials": 4}, "trials"),
        ({"methods": ["pipeline"], "reconstructor": "sam3d"}, "reconstructor"),  # no checkpoints here
        ({"methods": ["oracle"], "extra": 1}, "extra"),
    ],
)
def test_bad_benchmark_requests_are_422_naming_the_field_and_queue_nothing(tmp_path, body, field):
    with _client(tmp_path) as client:
        before = client.app.state.gateway.store.active_ids()
        r = client.post("/v1/benchmarks", json=body)
        assert r.status_code == 422, r.text
        assert field in r.text
        assert client.app.state.gateway.store.active_ids() == before


def test_cancel_stops_a_benchmark_and_keeps_what_ended(tmp_path):
    with _client(tmp_path, benchmark_window=1) as client:
        r = client.post("/v1/benchmarks", json={"methods": ["oracle"], "tasks": ["pound"], "scenes": 4})
        bid = r.json()["id"]
        deadline = time.time() + 120
        while client.get(f"/v1/benchmarks/{bid}").json()["done"] < 1 and time.time() < deadline:
            time.sleep(0.2)
        b = client.delete(f"/v1/benchmarks/{bid}").json()
        assert b["status"] == "cancelled" and 1 <= b["done"] < 4
        time.sleep(1.0)  # a feeder round: the running episode's job is cancelled, nothing more starts
        b2 = client.get(f"/v1/benchmarks/{bid}").json()
        launched = [e for e in b2["episodes"] if e["job_id"]]
        assert len(launched) <= b["done"] + 1
        for e in launched:
            assert client.get(f"/v1/jobs/{e['job_id']}").json()["status"] in ("succeeded", "cancelled")
        assert client.get("/v1/benchmarks/" + "0" * 32).status_code == 404
