"""Independent trajectory checks: forward kinematics from the URDF (own parser, not mplib/pinocchio) and
FCL collision tests (python-fcl via trimesh) of every link, the attached tool and the scene."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation
from trimesh.collision import CollisionManager

from services.common.robot import ARM_JOINTS, URDF
from services.planner.motion import Trajectory


def _origin(el: ET.Element | None) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    xyz = [float(v) for v in el.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in el.get("rpy", "0 0 0").split()]
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray


class PandaModel:
    """Links, joints and collision meshes read from ``panda.urdf``."""

    def __init__(self, urdf: Path = URDF) -> None:
        root = ET.parse(urdf).getroot()
        self.meshes: dict[str, tuple[trimesh.Trimesh, np.ndarray]] = {}
        for link in root.findall("link"):
            col = link.find("collision")
            if col is None:
                continue
            mesh = col.find("geometry/mesh")
            if mesh is not None:
                m = trimesh.load(urdf.parent / mesh.get("filename"), force="mesh")
                self.meshes[link.get("name")] = (m, _origin(col.find("origin")))
        self.joints = []
        for j in root.findall("joint"):
            axis = j.find("axis")
            self.joints.append(
                _Joint(
                    j.get("name"),
                    j.get("type"),
                    j.find("parent").get("link"),
                    j.find("child").get("link"),
                    _origin(j.find("origin")),
                    np.array([float(v) for v in (axis.get("xyz") if axis is not None else "0 0 1").split()]),
                )
            )

    def fk(self, q: np.ndarray, finger: float = 0.04) -> dict[str, np.ndarray]:
        """World poses (base at the origin) of every link for arm joints ``q`` (7,) and finger opening."""
        values = dict(zip(ARM_JOINTS, q, strict=True))
        values["panda_finger_joint1"] = values["panda_finger_joint2"] = finger
        poses = {"panda_link0": np.eye(4)}
        pending = list(self.joints)
        while pending:
            rest = []
            for j in pending:
                if j.parent not in poses:
                    rest.append(j)
                    continue
                M = np.eye(4)
                v = values.get(j.name, 0.0)
                if j.type in ("revolute", "continuous"):
                    M[:3, :3] = Rotation.from_rotvec(j.axis * v).as_matrix()
                elif j.type == "prismatic":
                    M[:3, 3] = j.axis * v
                poses[j.child] = poses[j.parent] @ j.origin @ M
            if len(rest) == len(pending):
                raise ValueError("URDF joint tree is disconnected")
            pending = rest
        return poses


@dataclass
class CheckReport:
    collision_free: bool
    first_collision: dict | None
    waypoints_checked: int


def check_trajectory(
    model: PandaModel,
    traj: Trajectory,
    obstacles: dict[str, trimesh.Trimesh],
    tool: trimesh.Trimesh | None = None,
    T_hand_tool: np.ndarray | None = None,
    attach_after: str = "grasp",
    allow_tool_with: tuple[str, ...] = (),
    interaction_from: int | None = None,
    table_z: float = 0.0,
    finger: float = 0.04,
) -> CheckReport:
    """Collision-check every waypoint of ``traj``.

    Robot links vs ``obstacles`` (world-frame meshes by name) and the table top at ``table_z`` (the base link
    excepted). ``tool`` (world frame, where it lies) is a static obstacle that only the hand and fingers may
    touch until the end of segment ``attach_after``; from then on it moves with the hand at ``T_hand_tool``
    and is checked against the obstacles, except ``allow_tool_with`` from waypoint ``interaction_from`` on.
    """
    static = CollisionManager()
    for name, mesh in obstacles.items():
        static.add_object(name, mesh)
    robot = CollisionManager()
    hulls = {}
    for link, (mesh, _) in model.meshes.items():
        robot.add_object(link, mesh)
        hulls[link] = mesh.convex_hull.vertices  # the lowest point of a mesh is a hull vertex
    tool_static = CollisionManager()
    carried = CollisionManager()
    if tool is not None:
        tool_static.add_object("tool", tool)
        carried.add_object("tool", tool)
    attach_at = next((b for n, _, b in traj.segments if n == attach_after), None)
    hand_links = {"panda_hand", "panda_leftfinger", "panda_rightfinger"}
    for i, q in enumerate(traj.positions):
        attached = tool is not None and attach_at is not None and i >= attach_at - 1
        poses = model.fk(q, finger)
        for link, (_, off) in model.meshes.items():
            T = poses[link] @ off
            robot.set_transform(link, T)
            if link != "panda_link0" and (hulls[link] @ T[:3, :3].T + T[:3, 3])[:, 2].min() < table_z - 1e-3:
                return CheckReport(False, {"waypoint": i, "link": link, "with": "table"}, i + 1)
        if obstacles:
            hit, pairs = robot.in_collision_other(static, return_names=True)
            if hit:
                link, other = sorted(pairs)[0]
                return CheckReport(False, {"waypoint": i, "link": link, "with": [other]}, i + 1)
        if tool is not None and not attached:
            hit, pairs = robot.in_collision_other(tool_static, return_names=True)
            bad = sorted(link for link, _ in pairs if link not in hand_links)
            if hit and bad:
                return CheckReport(False, {"waypoint": i, "link": bad[0], "with": ["tool"]}, i + 1)
        if attached and obstacles:
            carried.set_transform("tool", poses["panda_hand"] @ T_hand_tool)
            hit, pairs = carried.in_collision_other(static, return_names=True)
            names = {o for _, o in pairs}
            if interaction_from is not None and i >= interaction_from:
                names -= set(allow_tool_with)
            if hit and names:
                return CheckReport(False, {"waypoint": i, "link": "tool", "with": sorted(names)}, i + 1)
    return CheckReport(True, None, len(traj.positions))


def pose_error(model: PandaModel, q: np.ndarray, T_goal: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error deg) of panda_hand at ``q`` against ``T_goal``."""
    T = model.fk(q)["panda_hand"]
    d = float(np.linalg.norm(T[:3, 3] - T_goal[:3, 3]))
    ang = float(np.degrees(Rotation.from_matrix(T[:3, :3].T @ T_goal[:3, :3]).magnitude()))
    return d, ang
