"""A user's own RGB-D image with masks, on the embedded default (no VLM, no SAM3): a scene-kit capture is
sent as a camera image by ``examples/own_image.py`` (names and masks only, no answer key), grounded with
the geometric part segmenter and planned. The truth is read here only to check the regions."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from services.client import Grow2Client
from services.common.settings import Settings
from services.gateway.app import create_app
from services.simulator.io import write_scene
from services.simulator.scene import sample_scene

ROOT = Path(__file__).resolve().parents[2]


def _example():
    spec = importlib.util.spec_from_file_location("own_image", ROOT / "examples" / "own_image.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_own_image_with_masks_grounds_and_plans(tmp_path):
    scene = sample_scene("cut", 1)
    capture = write_scene(scene, tmp_path / "capture")
    body = _example().request(capture, "cut the cake")
    assert set(body["observation"]) == {"rgb", "depth", "intrinsics", "T_world_camera", "objects"}
    client = Grow2Client(http=TestClient(create_app(Settings(broker_url=None, artifacts_dir=tmp_path / "a"))))
    job = client.wait(client.submit(body).id, timeout=600)
    assert job.status == "succeeded", job.error
    r = job.result
    assert r.backends["objects"] == "client" and r.backends["part_masks"].startswith("geometric")
    assert r.selection.tool == "knife" and (r.selection.grasp_part, r.selection.function_part) == (
        "handle",
        "blade",
    )
    assert r.plan and r.plan.get("success"), r.plan
    _regions_on_the_knifes_parts(scene, r)


@pytest.mark.slow
def test_own_image_single_view_grounding_without_sam3(tmp_path):
    """The paper's single-view ablation on an uploaded image: the geometric parts of the registered mesh,
    seen from the observing camera, within the client's object masks, back-projected through the depth."""
    scene = sample_scene("cut", 1)
    capture = write_scene(scene, tmp_path / "capture")
    body = _example().request(capture, "cut the cake")
    body["options"] = {"grounding": "single-view", "plan": False, "n_views": 2}
    client = Grow2Client(http=TestClient(create_app(Settings(broker_url=None, artifacts_dir=tmp_path / "a"))))
    job = client.wait(client.submit(body).id, timeout=600)
    assert job.status == "succeeded", job.error
    r = job.result
    assert r.backends["part_masks"] == "geometric (mesh shape, observed view)"
    assert set(r.regions) == {"tool_grasp", "tool_function", "target_function"}
    _regions_on_the_knifes_parts(scene, r)


def _regions_on_the_knifes_parts(scene, r) -> None:
    """The grasp region lies on the knife's true handle, the function region on its blade."""
    knife = next(o for o in scene.objects if o.name == "knife")
    v = knife.world_vertices()
    parts = knife.mesh.part_names
    cent = {p: v[knife.mesh.faces[knife.mesh.face_part == parts.index(p)]].mean(axis=(0, 1)) for p in parts}
    for key, part, other in (("tool_grasp", "handle", "blade"), ("tool_function", "blade", "handle")):
        c = np.asarray(r.regions[key].centroid_world)
        assert np.linalg.norm(c - cent[part]) < np.linalg.norm(c - cent[other]), (key, c, cent)
