import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from services.gateway.app import create_app

client = TestClient(create_app())


def test_health_readiness_and_metrics():
    assert client.get("/healthz").json() == {"status": "ok"}
    r = client.get("/readyz").json()
    assert r["ready"] and r["mode"] == "embedded"
    assert "grow2_requests_total" in client.get("/metrics").text


def test_openapi_file_is_current():
    committed = json.loads((Path(__file__).parents[2] / "openapi" / "openapi.json").read_text())
    assert committed == json.loads(json.dumps(create_app().openapi(), sort_keys=True)), (
        "openapi/openapi.json is stale: run `grow2 openapi --out openapi/openapi.json`"
    )


@pytest.mark.parametrize(
    ("body", "status", "needle"),
    [
        ({"scene": {"task": "juggle"}}, 422, "unknown task"),
        ({"scene": {"task": "cut", "seed": -1}}, 422, "seed"),
        ({"scene": {"task": "cut", "occlusion": 3}}, 422, "occlusion"),
        ({"images": {"rgb": "..."}}, 501, "scene-kit scenes only"),
        ({}, 422, "give a scene"),
        ({"scene": {"task": "cut"}, "options": {"reconstructor": "nerf"}}, 422, "reconstructor"),
        ({"scene": {"task": "cut"}, "surprise": 1}, 422, "surprise"),
    ],
)
def test_bad_requests_get_a_4xx_with_a_message(body, status, needle):
    r = client.post("/v1/ground", json=body)
    assert r.status_code == status
    assert needle in r.text


@pytest.mark.slow
def test_ground_a_scene_kit_scene():
    r = client.post(
        "/v1/ground",
        json={
            "scene": {"task": "pound", "seed": 2, "occlusion": 0.3},
            "options": {"reconstructor": "oracle", "plan": False},
        },
    )
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["selection"]["target"] == "peg"
    assert set(out["regions"]) == {"tool_grasp", "tool_function", "target_function"}
    assert out["backends"]["reasoner"] == "knowledge" and out["timings"]["gateway_total"] > 0
    assert 'stage="fuse"' in client.get("/metrics").text
