"""The gateway in embedded mode (in-process executor): routes, validation, limits, batches."""

from __future__ import annotations

import base64
import io
import json
import tarfile
import time
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from services.common.settings import Settings
from services.common.vocab import SCENE_TASKS
from services.gateway.app import create_app, openapi_document

K = {"fx": 60.0, "fy": 60.0, "cx": 31.5, "cy": 23.5, "width": 64, "height": 48}
SCENE = {
    "scene": {"task": "pound", "seed": 2, "occlusion": 0.3},
    "options": {"reconstructor": "oracle", "plan": False, "n_views": 4},
}


def _client(tmp_path, **kw) -> TestClient:
    return TestClient(create_app(Settings(broker_url=None, artifacts_dir=tmp_path / "art", **kw)))


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    return _client(tmp_path_factory.mktemp("gw"))


def _png(a: np.ndarray) -> str:
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


def _npy(a: np.ndarray) -> str:
    buf = io.BytesIO()
    np.save(buf, a)
    return base64.b64encode(buf.getvalue()).decode()


def _obs(rgb=None, depth=None, intr=None, pose=None) -> dict:
    rgb = np.full((48, 64, 3), 120, np.uint8) if rgb is None else rgb
    depth = _png(np.full((48, 64), 700, np.uint16)) if depth is None else depth
    return {
        "observation": {
            "rgb": rgb if isinstance(rgb, str) else _png(rgb),
            "depth": depth,
            "intrinsics": intr or K,
            "T_world_camera": pose,
        },
        "instruction": "cut the cake",
    }


def test_health_readiness_metrics(client):
    assert client.get("/healthz").json() == {"status": "ok"}
    r = client.get("/readyz").json()
    assert r["ready"] and r["mode"] == "embedded"
    client.post("/v1/ground", json={})
    assert (
        'grow2_requests_total{method="POST",route="/v1/ground",status="422"}' in client.get("/metrics").text
    )


def test_openapi_file_is_current():
    committed = json.loads((Path(__file__).parents[2] / "openapi" / "openapi.json").read_text())
    assert committed == json.loads(json.dumps(openapi_document(), sort_keys=True)), (
        "openapi/openapi.json is stale: run `grow2 openapi --out openapi/openapi.json`"
    )


def test_scene_tasks_match_the_scene_kit():
    from services.simulator.task_table import TASKS

    assert tuple(TASKS) == SCENE_TASKS


def test_task_type_accepts_every_task_the_reasoner_knows():
    from typing import get_args

    from services.common.vocab import KNOWN_TASKS, TaskHint
    from services.reasoner.knowledge import TASK_ORDER

    assert get_args(TaskHint) == KNOWN_TASKS and set(TASK_ORDER) | {"other"} == set(KNOWN_TASKS)


BAD_JSON = [
    ({"scene": {"task": "juggle"}}, 422, "unknown task"),
    ({"scene": {"task": "cut", "seed": -1}}, 422, "seed"),
    ({"scene": {"task": "cut", "occlusion": 3}}, 422, "occlusion"),
    ({"scene": {"task": "cut", "candidates": 1, "acceptable": 2}}, 422, "cannot exceed candidates"),
    ({"scene": {"task": "cut", "candidates": 9}}, 422, "candidates"),
    ({}, 422, "exactly one of scene or observation"),
    ({"scene": {"task": "cut"}, "options": {"reconstructor": "nerf"}}, 422, "reconstructor"),
    ({"scene": {"task": "cut"}, "surprise": 1}, 422, "surprise"),
    ({"scene": {"task": "cut"}, "task_type": "juggle"}, 422, "task_type"),
    ({"scene": {"task": "cut"}, "instruction": "   "}, 422, "instruction is empty"),
    ({"scene": {"task": "cut"}, "options": {"n_views": 0}}, 422, "n_views"),
    ({**_obs(), "instruction": None}, 422, "instruction: required"),
    (_obs(rgb="not base64!"), 422, "observation.rgb: is not valid base64"),
    (_obs(rgb=base64.b64encode(b"hello").decode()), 422, "observation.rgb: is not a PNG or JPEG"),
    (_obs(rgb=np.zeros((48, 64), np.uint8).reshape(48, 64)), 501, "scene-kit scenes only"),  # grey is fine
    (_obs(depth=_png(np.full((40, 64), 700, np.uint16))), 422, "observation.depth: is 64×40, rgb is 64×48"),
    (_obs(depth=_png(np.full((48, 64, 3), 7, np.uint8))), 422, "must be 16-bit"),
    (_obs(depth=_npy(np.full((48, 64), np.nan, np.float32))), 422, "no valid pixel"),
    (_obs(depth=_npy(np.full((48, 64), -1.0, np.float32))), 422, "negative"),
    (_obs(depth=_npy(np.zeros((48, 64, 2), np.float32))), 422, "2-D"),
    (_obs(intr={**K, "fx": 0}), 422, "fx"),
    (_obs(intr={**K, "width": 640}), 422, "observation.intrinsics: say 640×48"),
    (_obs(pose=[[float("nan")] * 4] * 4), 422, "T_world_camera"),
    (_obs(pose=[[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), 422, "T_world_camera"),
    ({**_obs(), "options": {"reconstructor": "oracle"}}, 422, "oracle needs a scene-kit scene"),
    (_obs(), 501, "images need a VLM"),
    # the robot's state
    ({"scene": {"task": "cut"}, "robot": {"joints": [0.0] * 6}}, 422, "robot.joints"),
    ({"scene": {"task": "cut"}, "robot": {"joints": [0, 0, 0, 0.5, 0, 1, 0]}}, 422, "panda_joint4 = 0.5000"),
    ({"scene": {"task": "cut"}, "robot": {"joints": [0, 0, 0, -1, 0, 1, float("nan")]}}, 422, "joints"),
    ({"scene": {"task": "cut"}, "robot": {"gripper_width": 0.2}}, 422, "gripper_width"),
    ({"scene": {"task": "cut"}, "robot": {"table": "guess"}}, 422, "robot.table"),
    ({"scene": {"task": "cut"}, "robot": {"table": 3.0}}, 422, "robot.table"),
    ({"scene": {"task": "cut"}, "robot": {"base": [0, 0, 0]}}, 422, "base"),
    ({**_obs(), "robot": {"table": "estimate"}}, 422, "'estimate' needs T_world_camera"),
    # millimetres sent as float metres
    (_obs(depth=_npy(np.full((48, 64), 700.0, np.float32))), 422, "looks like millimetres"),
]


@pytest.mark.parametrize(("body", "status", "needle"), BAD_JSON)
def test_bad_requests_get_a_4xx_naming_the_field(client, body, status, needle):
    # Raw JSON text, so NaN literals reach the server as a careless client would send them.
    r = client.post("/v1/ground", content=json.dumps(body), headers={"content-type": "application/json"})
    assert r.status_code == status, r.text
    assert needle in r.text


def test_not_json_and_oversized_bodies(tmp_path):
    c = _client(tmp_path, max_body_bytes=100_000)
    r = c.post("/v1/ground", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422 and "not valid JSON" in r.text
    big = {"observation": {"rgb": "A" * 200_000, "depth": "A", "intrinsics": K}, "instruction": "x"}
    r = c.post("/v1/jobs", json=big)
    assert r.status_code == 413 and "exceeds" in r.json()["detail"]
    # Streamed without a length: still cut off.
    r = c.post(
        "/v1/jobs", content=iter([b"x" * 60_000, b"x" * 60_000]), headers={"content-type": "application/json"}
    )
    assert r.status_code == 413


def test_multipart_upload_is_validated(client):
    rgb = base64.b64decode(_png(np.full((48, 64, 3), 100, np.uint8)))
    depth = base64.b64decode(_png(np.full((48, 64), 650, np.uint16)))
    files = {"rgb": ("rgb.png", rgb, "image/png"), "depth": ("d.png", depth, "image/png")}
    ok = {"intrinsics": json.dumps(K), "instruction": "cut the cake"}
    r = client.post("/v1/ground", files=files, data=ok)
    assert r.status_code == 501 and "images need" in r.text  # valid, but no models configured
    r = client.post("/v1/ground", files=files, data={**ok, "intrinsics": "{"})
    assert r.status_code == 422 and "intrinsics: not valid JSON" in r.text
    r = client.post("/v1/ground", files={"rgb": files["rgb"]}, data=ok)
    assert r.status_code == 422 and "depth: required file" in r.text
    r = client.post("/v1/ground", files=files, data={"intrinsics": json.dumps(K)})
    assert r.status_code == 422 and "instruction: required" in r.text
    r = client.post("/v1/ground", files=files, data={**ok, "intrinsics": json.dumps({**K, "height": 50})})
    assert r.status_code == 422 and "intrinsics" in r.text
    r = client.post(
        "/v1/ground", files=files, data={**ok, "robot": json.dumps({"joints": [0, 0, 0, 1, 0, 1, 0]})}
    )
    assert r.status_code == 422 and "panda_joint4" in r.text
    r = client.post("/v1/ground", files=files, data={**ok, "robot": json.dumps({"table": "estimate"})})
    assert r.status_code == 422 and "'estimate' needs T_world_camera" in r.text


@pytest.mark.slow
def test_ground_jobs_events_artifacts_and_cancel(client):
    r = client.post("/v1/ground", json=SCENE)
    assert r.status_code == 200, r.text
    job = r.json()
    res = job["result"]
    assert job["status"] == "succeeded" and res["selection"]["target"] == "peg"
    assert set(res["regions"]) == {"tool_grasp", "tool_function", "target_function"}
    assert res["backends"]["reasoner"] == "knowledge" and res["timings"]["fuse"] > 0
    assert len(res["regions"]["tool_grasp"]["sample_world"]) == 256
    # Region artifacts: all points as .npz, PLY point clouds; unknown or path-like ids are 404.
    data = client.get(f"/v1/artifacts/{res['regions']['target_function']['artifacts']['data']}").content
    with np.load(io.BytesIO(data)) as z:
        assert len(z["points_world"]) == res["regions"]["target_function"]["points"]
    assert client.get("/v1/artifacts/" + "0" * 64).status_code == 404
    assert client.get("/v1/artifacts/..%2F..%2Fetc%2Fpasswd").status_code == 404
    # Async job + SSE: starts and ends per stage, the final event last.
    j = client.post("/v1/jobs", json=SCENE)
    assert j.status_code == 202
    jid = j.json()["id"]
    text = client.get(f"/v1/jobs/{jid}/events").text
    kinds = [line.split(": ", 1)[1] for line in text.splitlines() if line.startswith("event: ")]
    assert kinds[0] == "job" and kinds[-1] == "job" and kinds.count("stage_start") == kinds.count("stage_end")
    last = max(int(line[4:]) for line in text.splitlines() if line.startswith("id: "))
    resumed = client.get(f"/v1/jobs/{jid}/events", headers={"Last-Event-ID": str(last - 1)}).text
    assert resumed.count("event: ") == 1
    assert client.get(f"/v1/jobs/{jid}").json()["status"] == "succeeded"
    # Cancel: a queued/running job ends cancelled; an ended one keeps its status.
    assert client.delete(f"/v1/jobs/{jid}").json()["status"] == "succeeded"
    k = client.post("/v1/jobs", json=SCENE).json()["id"]
    c = client.delete(f"/v1/jobs/{k}").json()
    assert c["status"] == "cancelled" and c["result"] is None
    assert client.get("/v1/jobs/nope").status_code == 404


def test_api_keys_rate_limit_and_queue_bound(tmp_path):
    c = _client(tmp_path, api_keys="k1,k2", rate_limit_per_minute=2)
    assert c.get("/v1/jobs/x").status_code == 401
    assert c.post("/v1/jobs", json=SCENE, headers={"Authorization": "Bearer nope"}).status_code == 401
    h = {"Authorization": "Bearer k1"}
    bad = {**SCENE, "scene": {"task": "pound", "seed": 2}, "options": {"plan": False, "n_views": 1}}
    assert [c.post("/v1/jobs", json=bad, headers=h).status_code for _ in range(3)] == [202, 202, 429]
    r = c.post("/v1/jobs", json=bad, headers=h)
    assert int(r.headers["retry-after"]) >= 1
    assert (
        c.post("/v1/jobs", json=bad, headers={"Authorization": "Bearer k2"}).status_code == 202
    )  # own budget
    q = _client(tmp_path, max_active_jobs=1)
    codes = [q.post("/v1/jobs", json=bad).status_code for _ in range(2)]
    assert codes == [202, 503]


@pytest.mark.slow
def test_batches_report_per_item(client):
    fast = {
        "scene": {"task": "lift", "seed": 1},
        "options": {"reconstructor": "oracle", "plan": False, "n_views": 2},
    }
    r = client.post("/v1/batches", json={"requests": [fast, {**fast, "scene": {"task": "juggle"}}]})
    assert r.status_code == 202
    bid = r.json()["id"]
    deadline = time.time() + 120
    while time.time() < deadline:
        b = client.get(f"/v1/batches/{bid}").json()
        if b["counts"].get("succeeded", 0) + b["counts"].get("failed", 0) == 1:
            break
        time.sleep(0.2)
    assert b["counts"] == {"succeeded": 1, "rejected": 1}, b
    assert b["items"][1]["status"] == "rejected" and "unknown task" in b["items"][1]["error"]
    assert client.post("/v1/batches", json={"requests": []}).status_code == 422


@pytest.mark.slow
def test_archive_batch_of_scene_folders(client, scene_dir, tmp_path):
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as t:
        t.add(scene_dir, arcname="scenes/cut-3")
    opts = json.dumps({"reconstructor": "oracle", "plan": False, "n_views": 2})
    r = client.post(
        "/v1/batches/archive", files={"archive": ("s.tgz", buf.getvalue())}, data={"options": opts}
    )
    assert r.status_code == 202, r.text
    jid = r.json()["items"][0]["job_id"]
    deadline = time.time() + 120
    while (
        client.get(f"/v1/jobs/{jid}").json()["status"] not in ("succeeded", "failed")
        and time.time() < deadline
    ):
        time.sleep(0.2)
    job = client.get(f"/v1/jobs/{jid}").json()
    assert job["status"] == "succeeded", job["error"]
    assert job["result"]["answer_key"]["task"] == "cut" and job["result"]["regions"]
    # Unsafe archives are refused.
    evil = io.BytesIO()
    with tarfile.open(fileobj=evil, mode="w") as t:
        info = tarfile.TarInfo("../scene.json")
        info.size = 2
        t.addfile(info, io.BytesIO(b"{}"))
    r = client.post("/v1/batches/archive", files={"archive": ("e.tar", evil.getvalue())})
    assert r.status_code == 422 and "unsafe" in r.text
    r = client.post("/v1/batches/archive", files={"archive": ("x.tar", b"garbage")})
    assert r.status_code == 422 and "not a readable" in r.text


def _npy_header_only(shape) -> str:
    """A .npy whose header declares ``shape`` float32 but carries almost no data."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f4", "fortran_order": False, "shape": shape})
    return base64.b64encode(buf.getvalue() + b"\0" * 16).decode()


BAD_PARSE = [
    ('{"scene": {"task": "pound", "seed": ' + "9" * 5000 + "}}", "4300 digits"),
    ("[" * 100_000, "nested 100000 deep"),
    ('{"scene": {"task": "pound", "occlusion": NaN}}', "finite number"),
    (b'{"scene": "\xb2\xff"}', "not valid JSON"),
]


@pytest.mark.parametrize(("body", "needle"), BAD_PARSE)
def test_hostile_json_gets_422_not_500(client, body, needle):
    r = client.post("/v1/jobs", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422 and needle in r.text, r.text


def test_hostile_uploads_and_headers_get_4xx_not_500(client):
    r = client.post("/v1/jobs", json=_obs(depth=_npy_header_only((100_000, 100_000))))
    assert r.status_code == 422 and "exceeds the limit" in r.text
    r = client.post("/v1/jobs", json=_obs(depth=_npy_header_only((48, 64))))
    assert r.status_code == 422 and "truncated" in r.text
    files = {"rgb": ("r.png", b"x"), "depth": ("d.png", b"x")}
    form = {"intrinsics": json.dumps(K), "instruction": "cut", "options": "[" * 100_000}
    r = client.post("/v1/jobs", files=files, data=form)
    assert r.status_code == 422 and "options: JSON nested" in r.text
    r = client.post("/v1/jobs", json=_obs(rgb="not base64!"))
    assert "observation.rgb: is not valid base64" in r.text and "observation.observation" not in r.text
    jid = client.post("/v1/jobs", json=SCENE | {"options": {"plan": False, "n_views": 1}}).json()["id"]
    for last in ("\xb2", "9" * 5000):
        r = client.get(f"/v1/jobs/{jid}/events", headers={"Last-Event-ID": last.encode("latin-1")})
        assert r.status_code == 200 and "event: job" in r.text
    assert client.get("/v1/artifacts/" + "a" * 64 + "%0A").status_code == 404


def test_a_refused_batch_spends_no_quota(tmp_path):
    c = _client(tmp_path, rate_limit_per_minute=2)
    one = {"scene": {"task": "pound", "seed": 2}, "options": {"plan": False, "n_views": 1}}
    assert c.post("/v1/batches", json={"requests": [one] * 3}).status_code == 429  # 3 > 2: refused whole
    assert [c.post("/v1/jobs", json=one).status_code for _ in range(3)] == [202, 202, 429]


@pytest.mark.slow
def test_a_job_its_events_artifacts_and_batches_belong_to_its_key(tmp_path):
    c = _client(tmp_path, api_keys="k1,k2")
    k1, k2 = {"Authorization": "Bearer k1"}, {"Authorization": "Bearer k2"}
    fast = {
        "scene": {"task": "lift", "seed": 1},
        "options": {"reconstructor": "oracle", "plan": False, "n_views": 2},
    }
    r = c.post("/v1/ground?wait=120", json=fast, headers=k1)
    assert r.status_code == 200 and r.json()["status"] == "succeeded", r.text
    job = r.json()
    glb = job["result"]["meshes"]["tool"]["glb"]
    assert c.get(f"/v1/artifacts/{glb}", headers=k1).status_code == 200
    for method, url in [
        ("get", f"/v1/jobs/{job['id']}"),
        ("get", f"/v1/jobs/{job['id']}/events"),
        ("delete", f"/v1/jobs/{job['id']}"),
        ("get", f"/v1/artifacts/{glb}"),
    ]:
        assert getattr(c, method)(url, headers=k2).status_code == 404, url
    b = c.post("/v1/batches", json={"requests": [fast]}, headers=k1).json()
    assert c.get(f"/v1/batches/{b['id']}", headers=k2).status_code == 404
    assert c.get(f"/v1/batches/{b['id']}", headers=k1).status_code == 200


def _zip(files: dict[str, bytes], links: tuple[str, ...] = ()) -> bytes:
    import stat
    import zipfile

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            info = zipfile.ZipInfo(name)
            if name in links:
                info.external_attr = (stat.S_IFLNK | 0o777) << 16
            z.writestr(info, data, zipfile.ZIP_DEFLATED)
    return buf.getvalue()


def test_hostile_archives_are_refused_before_they_cost_anything(tmp_path, scene_dir):
    c = _client(tmp_path, max_archive_bytes=50 * 2**20)
    post = lambda data: c.post("/v1/batches/archive", files={"archive": ("a.zip", data)})  # noqa: E731
    bomb = _zip({"s/scene.json": b"{}", "s/rgb.png": b"\0" * (100 * 2**20)})  # ~100 KB holding 100 MiB
    assert len(bomb) < 2**20
    r = post(bomb)
    assert r.status_code == 422 and "uncompressed" in r.text
    r = post(_zip({"s/scene.json": b"{}", "s/rgb.png": b"/etc/passwd"}, links=("s/rgb.png",)))
    assert r.status_code == 422 and "is a link" in r.text
    good = {f"s/{p.name}": p.read_bytes() for p in scene_dir.iterdir() if p.is_file()}
    good |= {f"s/meshes/{p.name}": p.read_bytes() for p in (scene_dir / "meshes").iterdir()}
    r = post(_zip({**good, "s/scene.json": b"{}"}))
    assert (
        r.status_code == 422 and "s/scene.json: not a scene record" in r.text and str(tmp_path) not in r.text
    )
    big = io.BytesIO()
    Image.fromarray(np.zeros((1000, 1200, 3), np.uint8)).save(big, format="PNG")
    r = post(_zip({**good, "s/rgb.png": big.getvalue()}))
    assert r.status_code == 422 and "s/rgb.png: 1200×1000, the scene says" in r.text
    assert post(_zip(good)).status_code == 202


def test_an_unwritable_artifact_store_makes_the_gateway_unready_not_broken(tmp_path):
    import shutil

    c = _client(tmp_path)
    assert c.get("/readyz").status_code == 200
    art = tmp_path / "art"
    shutil.rmtree(art)
    art.write_text("a file where the artifact folder was")  # as a full or read-only disk would refuse
    r = c.get("/readyz")
    assert r.status_code == 503 and "artifact store not writable" in r.json()["detail"]
    r = c.post("/v1/batches/archive", files={"archive": ("a.tar", b"garbage")})
    assert r.status_code == 422  # checked before anything is stored


def test_docs_and_redoc_work_without_internet(client):
    """The pages load their scripts from the gateway itself, never from a CDN."""
    for page, script in (("/docs", "swagger-ui-bundle.js"), ("/redoc", "redoc.standalone.js")):
        html = client.get(page)
        assert html.status_code == 200 and f"/static-offline-docs/{script}" in html.text
        assert "cdn.jsdelivr" not in html.text and "unpkg" not in html.text
        js = client.get(f"/static-offline-docs/{script}")
        assert js.status_code == 200 and len(js.content) > 100_000
    assert client.get("/openapi.json").json()["info"]["title"].startswith("GROW")


def test_viewer_and_recording_need_a_succeeded_grounding_job():
    from fastapi import HTTPException

    from services.gateway.routes.jobs import _grounded

    for job, needle in (
        ({"id": "a", "status": "running", "result": None}, "is running"),
        ({"id": "b", "status": "failed", "result": None}, "is failed"),
        ({"id": "c", "status": "succeeded", "result": {"episode": 1}}, "not a grounding job"),
    ):
        with pytest.raises(HTTPException) as e:
            _grounded(job, "the viewer shows a succeeded grounding job")
        assert e.value.status_code == 409 and needle in e.value.detail
    ok = {"id": "d", "status": "succeeded", "result": {"selection": {}, "observation": {}}}
    assert _grounded(ok, "") is ok
