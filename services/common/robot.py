"""The Franka Panda every service shares: its model files (URDF from the pybullet wheel, Apache-2.0;
collision meshes re-exported, SRDF generated — ``assets/build_panda.py``), joint names, home configuration
and gripper geometry. The planner plans with these kinematics and the simulator executes with the same.

Frames: the Panda's base is the world origin (z up, on the table top z = 0). Joint positions in rad, finger
positions in m (each finger's opening; the gripper's width is twice that).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

PANDA_DIR = Path(__file__).resolve().parent / "assets" / "panda"
URDF = PANDA_DIR / "panda.urdf"
SRDF = PANDA_DIR / "panda.srdf"
ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
FINGER_JOINTS = ["panda_finger_joint1", "panda_finger_joint2"]
HAND_LINKS = ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
FINGER_LINKS = ["panda_leftfinger", "panda_rightfinger"]


def _arm_limits() -> tuple[tuple[float, float], ...]:
    """The 7 arm joints' position limits (rad) as the URDF states them (what the planner plans within)."""
    joints = {j.get("name"): j.find("limit") for j in ET.parse(URDF).getroot().iter("joint")}
    return tuple((float(joints[n].get("lower")), float(joints[n].get("upper"))) for n in ARM_JOINTS)


ARM_LIMITS = _arm_limits()
HOME = np.array([0.0, -0.6, 0.0, -2.3, 0.0, 1.7, 0.785, 0.04, 0.04])  # 7 arm joints + 2 fingers
MAX_OPENING = 0.08  # m, gripper width fully open (0.04 per finger)
FINGER_Z = 0.0584  # m, finger base along the hand's z
TCP_Z = 0.105  # m, fingertip centre along the hand's z


def start_configuration(q, name: str = "start_q") -> np.ndarray:
    """(9,) arm joints + finger openings from 7 arm joints (fingers fully open) or all 9; raises
    ``InvalidInputError`` naming ``name`` for anything else or a non-finite value."""
    from services.common.errors import InvalidInputError

    a = np.asarray(q, dtype=np.float64)
    if a.shape == (7,):
        a = np.concatenate([a, [MAX_OPENING / 2, MAX_OPENING / 2]])
    if a.shape != (9,) or not np.isfinite(a).all():
        raise InvalidInputError(name, f"expected 7 or 9 finite joint positions, got {np.shape(q)}")
    return a


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` rad about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def _origin(el: ET.Element | None) -> np.ndarray:
    """A URDF ``<origin xyz rpy>`` as a 4×4 (rpy: fixed-axis roll, pitch, yaw: Rz · Ry · Rx)."""
    T = np.eye(4)
    if el is None:
        return T
    r, p, y = (float(v) for v in el.get("rpy", "0 0 0").split())
    ex, ey, ez = np.eye(3)
    T[:3, :3] = _rot(ez, y) @ _rot(ey, p) @ _rot(ex, r)
    T[:3, 3] = [float(v) for v in el.get("xyz", "0 0 0").split()]
    return T


class Kinematics:
    """The Panda's kinematic tree from ``panda.urdf`` (numpy only, no pinocchio): joints in tree order and
    each link's collision mesh file (STL, link frame) with its origin. ``fk`` gives every link's pose in the
    base frame."""

    def __init__(self, urdf: Path = URDF) -> None:
        root = ET.parse(urdf).getroot()
        self.meshes: dict[str, tuple[Path, np.ndarray]] = {}
        for link in root.findall("link"):
            col = link.find("collision")
            mesh = None if col is None else col.find("geometry/mesh")
            if mesh is not None:
                self.meshes[link.get("name")] = (
                    urdf.parent / mesh.get("filename"),
                    _origin(col.find("origin")),
                )
        joints = []
        for j in root.findall("joint"):
            axis = j.find("axis")
            a = np.array([float(v) for v in (axis.get("xyz") if axis is not None else "0 0 1").split()])
            joints.append(
                (j.get("name"), j.get("type"), j.find("parent").get("link"), j.find("child").get("link"),
                 _origin(j.find("origin")), a / max(float(np.linalg.norm(a)), 1e-12))
            )  # fmt: skip
        order, known = [], {"panda_link0"}
        while joints:  # parents before children
            ready = [j for j in joints if j[2] in known]
            if not ready:
                raise ValueError("URDF joint tree is disconnected")
            order += ready
            known |= {j[3] for j in ready}
            joints = [j for j in joints if j[3] not in known]
        self.joints = order

    def fk(self, q: np.ndarray, finger: float = 0.04) -> dict[str, np.ndarray]:
        """Base-frame poses (4, 4) of every link for arm joints ``q`` (7,) rad and each finger's opening (m)."""
        values = dict(zip(ARM_JOINTS, np.asarray(q, dtype=np.float64), strict=True))
        values["panda_finger_joint1"] = values["panda_finger_joint2"] = finger
        poses = {"panda_link0": np.eye(4)}
        for name, kind, parent, child, origin, axis in self.joints:
            M = np.eye(4)
            v = values.get(name, 0.0)
            if kind in ("revolute", "continuous"):
                M[:3, :3] = _rot(axis, v)
            elif kind == "prismatic":
                M[:3, 3] = axis * v
            poses[child] = poses[parent] @ origin @ M
        return poses
