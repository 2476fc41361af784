"""Independent trajectory checks: forward kinematics from the URDF (own parser, not mplib/pinocchio) and
FCL collision tests (python-fcl via trimesh) of every link, the attached tool and the scene."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation
from trimesh.collision import CollisionManager

from services.common.robot import URDF, Kinematics
from services.planner.motion import Trajectory


class PandaModel(Kinematics):
    """Links, joints and collision meshes read from ``panda.urdf`` (the kinematics are
    ``services.common.robot.Kinematics``; the meshes loaded here as trimesh objects for FCL)."""

    def __init__(self, urdf: Path = URDF) -> None:
        super().__init__(urdf)
        self.meshes: dict[str, tuple[trimesh.Trimesh, np.ndarray]] = {  # type: ignore[assignment]
            link: (trimesh.load(path, force="mesh"), origin) for link, (path, origin) in self.meshes.items()
        }
        # The lowest point of a link mesh is a vertex of its hull (link frame, (n, 3) m).
        self.hulls = {link: mesh.convex_hull.vertices for link, (mesh, _) in self.meshes.items()}
        self._local = threading.local()

    def robot_manager(self) -> CollisionManager:
        """The links' FCL collision manager, built once per thread (its BVHs cost ~40 ms; callers set every
        link's transform before a query)."""
        m = getattr(self._local, "robot", None)
        if m is None:
            m = self._local.robot = CollisionManager()
            for link, (mesh, _) in self.meshes.items():
                m.add_object(link, mesh)
        return m


@lru_cache(maxsize=1)
def panda_model() -> PandaModel:
    """The process's shared :class:`PandaModel` (read-only after construction; per-thread managers)."""
    return PandaModel()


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
    robot, hulls = model.robot_manager(), model.hulls
    carried = CollisionManager()  # the tool: where it lies until it is attached, then moved with the hand
    if tool is not None:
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
            hit, pairs = robot.in_collision_other(carried, return_names=True)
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
