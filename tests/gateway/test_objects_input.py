"""``observation.objects``: the client's own named masks are validated field by field (4xx naming the
object), and with them an uploaded image needs no VLM or SAM3 (no 501)."""

from __future__ import annotations

import base64
import io
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from services.common.observation import rle_encode
from services.common.settings import Settings
from services.gateway.app import create_app

K = {"fx": 60.0, "fy": 60.0, "cx": 31.5, "cy": 23.5, "width": 64, "height": 48}


def _png(a: np.ndarray) -> str:
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


def _mask(x0: int, x1: int) -> np.ndarray:
    m = np.zeros((48, 64), np.uint8)
    m[10:30, x0:x1] = 255
    return m


def _body(objects) -> dict:
    return {
        "observation": {
            "rgb": _png(np.full((48, 64, 3), 120, np.uint8)),
            "depth": _png(np.full((48, 64), 700, np.uint16)),
            "intrinsics": K,
            "objects": objects,
        },
        "instruction": "pound the peg",
        "options": {"plan": False},
    }


GOOD = [
    {"name": "hammer", "mask": _png(_mask(5, 30))},
    {"name": "peg", "mask": rle_encode(_mask(40, 50) > 0)},
]


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    art = tmp_path_factory.mktemp("gw") / "art"
    return TestClient(create_app(Settings(broker_url=None, artifacts_dir=art)))


BAD = [
    ([GOOD[0]], "objects: List should have at least 2 items"),
    ([GOOD[0], {**GOOD[0]}], "object names repeat: hammer"),
    ([GOOD[0], {"name": "peg", "mask": "%%%"}], "objects[1].mask: is not valid base64"),
    ([GOOD[0], {"name": "peg", "mask": _png(np.zeros((48, 64), np.uint8))}], "objects[1].mask: is empty"),
    ([GOOD[0], {"name": "peg", "mask": _png(np.full((20, 20), 255, np.uint8))}], "objects[1].mask: is 20×20"),
    ([GOOD[0], {"name": "peg", "mask": {"size": [48, 64], "counts": [5, 7]}}], "run lengths sum to 12"),
    ([GOOD[0], {"name": "peg", "mask": {"size": [4, 4], "counts": [16]}}], "size [4, 4] differs"),
    ([GOOD[0], {**GOOD[1], "colour": "red"}], "objects.1.colour: Extra inputs are not permitted"),
    ([GOOD[0], {**GOOD[1], "parts": ["head", "head"]}], "part names repeat"),
    ([GOOD[0], {**GOOD[1], "name": "  "}], "name is empty"),
]


@pytest.mark.parametrize(("objects", "needle"), BAD)
def test_bad_objects_get_422_naming_the_object(client, objects, needle):
    r = client.post("/v1/jobs", json=_body(objects))
    assert r.status_code == 422 and needle in r.text, r.text


def test_a_mask_without_depth_is_refused(client):
    body = _body(GOOD)
    depth = np.full((48, 64), 700, np.uint16)
    depth[:, 40:50] = 0  # the peg's pixels have no depth
    body["observation"]["depth"] = _png(depth)
    r = client.post("/v1/jobs", json=body)
    assert r.status_code == 422 and "'peg' covers 0 pixels with depth" in r.text, r.text


def _finished(client, job_id: str) -> dict:
    for _ in range(600):
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in ("succeeded", "failed", "cancelled"):
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} did not finish")


def test_with_objects_an_image_needs_no_vlm_or_sam3(client):
    r = client.post("/v1/jobs", json=_body([dict(GOOD[0], parts=["Handle", "head"]), GOOD[1]]))
    assert r.status_code == 202, r.text  # without objects this server answers 501 (no VLM, no SAM3)
    job = _finished(client, r.json()["id"])
    # a flat grey plane holds no tool: the job fails with a reason, after the client's names were used
    assert job["status"] in ("succeeded", "failed"), job
    without = client.post(
        "/v1/jobs", json={**_body(GOOD), "observation": {**_body(GOOD)["observation"], "objects": None}}
    )
    assert without.status_code == 501


def test_multipart_objects_field(client):
    import json

    files = {
        "rgb": ("rgb.png", base64.b64decode(_body(GOOD)["observation"]["rgb"]), "image/png"),
        "depth": ("depth.png", base64.b64decode(_body(GOOD)["observation"]["depth"]), "image/png"),
    }
    data = {"intrinsics": json.dumps(K), "instruction": "pound the peg", "options": '{"plan": false}'}
    ok = client.post("/v1/jobs", files=files, data={**data, "objects": json.dumps(GOOD)})
    assert ok.status_code == 202, ok.text
    _finished(client, ok.json()["id"])
    bad = client.post("/v1/jobs", files=files, data={**data, "objects": json.dumps(GOOD[:1])})
    assert bad.status_code == 422 and "at least 2" in bad.text, bad.text
