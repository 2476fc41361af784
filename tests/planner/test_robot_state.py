"""The robot's state in a plan: a start configuration other than home, a table at another height, the table
estimated from depth, and what the plan reports (frames, quaternions, gripper commands)."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from services.common.robot import HOME
from services.planner.check import PandaModel, check_trajectory
from services.planner.skills import RegionGeometry
from services.planner.table import estimate_table, robot_state
from services.planner.tool_use import plan_tool_use
from services.simulator.objects import build_object
from services.simulator.scene import rot_z, translation

START = np.array([0.3, -0.3, -0.2, -2.0, 0.1, 1.9, 0.5])  # within the limits, arm above the table


def _placed(cat, at, z, yaw=0.0, seed=0):
    m = build_object(cat, seed)
    T = translation([at[0], at[1], z]) @ rot_z(yaw)
    return m, trimesh.Trimesh(m.vertices @ T[:3, :3].T + T[:3, 3], m.faces, process=False)


def _region(m, tm, part, n=3000):
    return RegionGeometry.from_faces(
        np.asarray(tm.vertices), m.faces[m.face_part == m.part_names.index(part)], n
    )


def _pound(z):
    tm_, tool = _placed("hammer", (0.45, 0.25), z, 0.3)
    gm_, target = _placed("peg", (0.55, -0.1), z)
    return (
        tool,
        target,
        (_region(tm_, tool, "handle"), _region(tm_, tool, "head"), _region(gm_, target, "head")),
    )


@pytest.mark.slow
def test_a_plan_starts_from_the_given_joints_over_a_raised_table_and_says_how_to_drive_the_gripper():
    z = 0.06  # the robot stands 6 cm below the table top
    tool, target, regions = _pound(z)
    out = plan_tool_use("pound", tool, target, *regions, start_q=START, table_z=z)
    assert out.success, out.failure
    traj = out.motion.trajectory
    np.testing.assert_allclose(traj.positions[0], START, atol=1e-9)
    # No robot link below the raised table top (the base excepted), by our own forward kinematics.
    rep = check_trajectory(
        PandaModel(),
        traj,
        {"target": target},
        tool=tool,
        T_hand_tool=np.linalg.inv(out.grasp.T_world_ee),
        allow_tool_with=("target",),
        interaction_from=traj.segments[4][1],
        table_z=z,
        finger=out.motion.finger_opening,
    )
    assert rep.collision_free, rep.first_collision
    d = out.to_dict()
    assert d["frame"] == "base"
    kinds = [(s["type"], s.get("command") or s.get("segment")) for s in d["steps"]]
    assert kinds[0] == ("gripper", "open") and kinds[1:3] == [("move", "pre-grasp"), ("move", "grasp")]
    assert kinds[3] == ("gripper", "close") and [k for k in kinds if k[0] == "gripper"] == kinds[0:1] + [
        kinds[3]
    ]
    assert [s["segment"] for s in d["steps"] if s["type"] == "move"] == [n for n, _, _ in traj.segments]
    close = d["steps"][3]
    assert (
        close["width"] == pytest.approx(out.grasp.width, abs=1e-4) and close["width"] < d["steps"][0]["width"]
    )
    for p in [d["grasp"]["pose"], *[e["pose"] for e in d["ee_poses"]]]:
        M = np.asarray(p["matrix"])
        assert p["frame"] == "base" and p["quaternion_xyzw"][3] >= 0
        np.testing.assert_allclose(Rotation.from_quat(p["quaternion_xyzw"]).as_matrix(), M[:3, :3], atol=1e-9)
        np.testing.assert_allclose(p["position"], M[:3, 3])


@pytest.mark.slow
def test_the_table_height_moves_the_collision_world():
    """The same raised scene planned as if the table were at z = 0.3 m: the objects sit inside the table, so
    no grasp or start passes; at its true height it plans."""
    tool, target, regions = _pound(0.06)
    out = plan_tool_use("pound", tool, target, *regions, table_z=0.30)
    assert not out.success


@pytest.mark.slow
def test_a_start_configuration_in_collision_fails_with_that_reason():
    tool, target, regions = _pound(0.0)
    into_table = HOME.copy()
    into_table[1], into_table[3] = 1.7, -0.3  # shoulder forward, elbow straight: the hand is in the table
    out = plan_tool_use("pound", tool, target, *regions, start_q=into_table)
    assert not out.success and "start" in out.failure and "collision" in out.failure, out.failure


def _table_scene(z, tilt_deg=0.0, n=4000, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform([0.2, -0.4], [0.9, 0.4], (n, 2))
    R = Rotation.from_euler("x", tilt_deg, degrees=True).as_matrix()
    pts = np.c_[xy, np.zeros(n)] @ R.T + [0, 0, z] + rng.normal(0, 0.001, (n, 3))
    normals = np.tile(R[:, 2], (n, 1))
    obj = rng.uniform([0.5, 0.0, z], [0.55, 0.05, z + 0.05], (500, 3))
    wall = np.c_[np.full(1000, 1.2), rng.uniform(-0.4, 0.4, 1000), rng.uniform(z - 0.3, z + 0.3, 1000)]
    return np.r_[pts, wall], np.r_[normals, np.tile([-1.0, 0, 0], (1000, 1))], obj


def test_the_table_estimate_finds_the_level_plane_the_objects_stand_on():
    for z in (0.0, 0.043, -0.12):
        p, n, obj = _table_scene(z)
        est = estimate_table(p, n, obj)
        assert est.z == pytest.approx(z, abs=0.0015) and est.points > 1000, (z, est)
    p, n, obj = _table_scene(0.02, tilt_deg=30.0)  # no level surface: nothing is guessed
    est = estimate_table(p, n, obj)
    assert est.z is None and "level points" in est.reason


def test_robot_state_from_the_request():
    s = robot_state(None)
    np.testing.assert_array_equal(s.start_q, HOME) and s.table_z == 0.0
    s = robot_state({"joints": START.tolist(), "gripper_width": 0.02, "table": 0.05})
    np.testing.assert_allclose(s.start_q, [*START, 0.01, 0.01])
    assert s.table_z == 0.05 and s.describe()["sources"] == {"start_joints": "request", "table_z": "request"}
    p, n, obj = _table_scene(0.03)
    s = robot_state({"table": "estimate"}, estimate_table(p, n, obj))
    assert s.table_z == pytest.approx(0.03, abs=0.0015) and "estimated" in s.sources["table_z"]
    p, n, obj = _table_scene(0.03, tilt_deg=30.0)
    why = robot_state({"table": "estimate"}, estimate_table(p, n, obj))
    assert isinstance(why, str) and "no table found" in why
