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
