"""The robot's state through the embedded service: the plan starts from the request's joints, the table is
estimated from the depth image (the scene kit's table top is z = 0), and the result names its frames."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scipy.spatial.transform import Rotation

from services.common.settings import Settings
from services.gateway.app import create_app

START = [0.3, -0.3, -0.2, -2.0, 0.1, 1.9, 0.5]


@pytest.mark.slow
def test_a_scene_job_plans_from_the_given_joints_on_the_estimated_table(tmp_path):
    client = TestClient(create_app(Settings(broker_url=None, artifacts_dir=tmp_path / "a")))
    body = {
        "scene": {"task": "pound", "seed": 2},
        "robot": {"joints": START, "gripper_width": 0.06, "table": "estimate"},
        "options": {"reconstructor": "oracle", "n_views": 2},
    }
    r = client.post("/v1/ground?wait=600", json=body)
    assert r.status_code == 200, r.text
    job = r.json()
    assert job["status"] == "succeeded", job["error"]
    res = job["result"]
    plan = res["plan"]
    assert plan["success"], plan["failure"]
    robot = plan["robot"]
    assert robot["sources"]["start_joints"] == "request" and "estimated" in robot["sources"]["table_z"]
    assert abs(robot["table_z"]) < 0.003 and robot["gripper_width"] == pytest.approx(0.06)
    np.testing.assert_allclose(plan["trajectory"]["positions"][0], START, atol=1e-9)
    assert [s["command"] for s in plan["steps"] if s["type"] == "gripper"] == ["open", "close"]
    assert set(res["frames"]) == {"base", "camera"}
    sel = res["selection"]
    assert sel["grasp_part"] == sel["function_part"] == sel["tool"] == "block"  # a one-part tool, and said so
    assert any(
        "the block has one part: tool_grasp and tool_function are the same region" in w
        for w in res["warnings"]
    )
    cam = res["observation"]["camera_pose"]
    T = np.asarray(res["observation"]["T_world_camera"])
    assert cam["frame"] == "base"
    np.testing.assert_allclose(Rotation.from_quat(cam["quaternion_xyzw"]).as_matrix(), T[:3, :3], atol=1e-9)
