"""The planning stage as one function: key poses + grasps + a Panda trajectory for a tool-use task."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache

import numpy as np
import trimesh

from services.common.geometry import pose_out
from services.common.robot import HOME
from services.planner.check import check_trajectory, panda_model
from services.planner.config import KeyPoseSettings, MotionSettings
from services.planner.grasps import AntipodalSampler, Grasp, GraspSampler, GripperModel
from services.planner.motion import MotionResult, PandaPlanner
from services.planner.skills import RegionGeometry, key_poses
from services.planner.skills.base import KeyPosePlan
from services.planner.skills.lift import held_by_function, near_inserted_end
from services.planner.skills.pour import opening_cover


@dataclass
class PlanOutput:
    """Everything the client gets back: the object-level key poses of the chosen variant, the grasp, the
    end-effector key poses, the trajectory (or why every attempt failed) and stage timings (s)."""

    task: str
    success: bool
    key_poses: list[dict]
    grasp: Grasp | None
    ee_poses: list[tuple[str, np.ndarray]]
    motion: MotionResult | None
    n_grasps: int
    timings: dict = field(default_factory=dict)
    failure: str | None = None

    def to_dict(self) -> dict:
        """JSON-safe. Hand poses (``panda_hand``) are in the base frame, each as ``T_world_ee`` (row-major
        4×4) and as ``pose`` (frame name, position, quaternion xyzw); ``steps`` interleaves the trajectory's
        segments with the gripper commands a robot executes between them."""
        traj = self.motion.trajectory if self.motion and self.motion.trajectory else None
        return {
            "task": self.task,
            "success": self.success,
            "failure": self.failure,
            "frame": "base",
            "key_poses": self.key_poses,
            "grasp": None
            if self.grasp is None
            else {
                "T_world_ee": self.grasp.T_world_ee.tolist(),
                "pose": pose_out(self.grasp.T_world_ee, "base"),
                "width": self.grasp.width,
                "opening": self.grasp.opening,
                "score": self.grasp.score,
            },
            "ee_poses": [
                {"name": n, "T_world_ee": T.tolist(), "pose": pose_out(T, "base")} for n, T in self.ee_poses
            ],
            "trajectory": None if traj is None else traj.to_dict(),
            "steps": [] if traj is None or self.grasp is None else steps(traj, self.grasp),
            "attempt_failures": [] if self.motion is None else self.motion.failures,
            "screened_pairs": [] if self.motion is None else self.motion.screened,
            "n_grasps": self.n_grasps,
            "timings": self.timings,
        }


def surface_points(mesh: trimesh.Trimesh, n: int = 1500) -> np.ndarray:
    """(V + n, 3) the mesh's vertices and ``n`` area-uniform surface samples (fixed seed): what table and
    obstacle clearances are measured on (a box's flat faces have vertices at their corners only)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if len(mesh.faces) == 0:
        return v
    samples, _ = trimesh.sample.sample_surface(mesh, n, seed=0)
    return np.concatenate([v, np.asarray(samples, dtype=np.float64)])


def obstacle_points(
    obstacles: list[trimesh.Trimesh], point_cloud: np.ndarray | None = None, n: int = 1500
) -> np.ndarray | None:
    """(M, 3) world points of everything but the tool and the target: the observed ``point_cloud`` and
    :func:`surface_points` of each obstacle mesh; None when there is neither."""
    parts = [surface_points(m, n) for m in obstacles]
    if point_cloud is not None and len(point_cloud):
        parts.append(np.asarray(point_cloud, dtype=np.float64).reshape(-1, 3))
    return np.concatenate(parts) if parts else None


@cache
def _hand_points() -> np.ndarray:
    """(P, 3) points filling the Panda hand's body (its frame, m), built once."""
    g = GripperModel()
    return g.fill_points(g.hand)


def hand_cover(grasp: Grasp, opening: RegionGeometry, s: KeyPoseSettings) -> float:
    """Share (0–1) of the vessel's ``opening`` (world frame) the hand's body lies over at ``grasp``, within
    ``pour_cover_height`` above it (:func:`~services.planner.skills.pour.opening_cover`)."""
    T = grasp.T_world_ee
    return opening_cover(_hand_points() @ T[:3, :3].T + T[:3, 3], opening, s.pour_cover_height)


def grasp_demotion(
    task: str, tool_fn: RegionGeometry, s: KeyPoseSettings, grasp_region: RegionGeometry | None = None
) -> Callable[[Grasp], bool] | None:
    """What a task would rather not grasp (the sampler's ``demote``), or None. Pour: a hand over more
    than ``pour_max_cover`` of the vessel's opening (the function region; :func:`hand_cover`) — the tipped
    content pours onto it. Lift with a tool held by the part that goes in (``grasp_region`` given and
    :func:`~services.planner.skills.lift.held_by_function`: a pen's barrel, a stick): a grasp that would
    be under ``lift_hand_reach`` before the socket centre at the post-insert pose whichever end goes in (the
    inserted end goes ``insert_distance`` - ``insert_offset`` past it;
    :func:`~services.planner.skills.lift.near_inserted_end`)."""
    if task == "pour":
        return lambda g: hand_cover(g, tool_fn, s) > s.pour_max_cover
    if task == "lift" and grasp_region is not None and held_by_function(tool_fn, grasp_region):
        reach = s.insert_distance - s.insert_offset + s.lift_hand_reach  # from the inserted end
        return lambda g: near_inserted_end(g.tcp, tool_fn, reach)
    return None


def hand_clearances(plan: KeyPosePlan) -> dict[str, float]:
    """Key-pose name → how far (m) the hand keeps from the target there, for the key poses of ``plan`` (a
    ``KeyPosePlan``) that ask (``constraint["hand_clearance"]``)."""
    return {
        k.name: float(k.constraint["hand_clearance"]) for k in plan.poses if "hand_clearance" in k.constraint
    }


def plan_tool_use(
    task: str,
    tool: trimesh.Trimesh,
    target: trimesh.Trimesh,
    grasp_region: RegionGeometry,
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    obstacles: list[trimesh.Trimesh] | None = None,
    start_q: np.ndarray = HOME,
    table_z: float = 0.0,
    settings: KeyPoseSettings | None = None,
    sampler: GraspSampler | None = None,
    motion: MotionSettings | None = None,
    sweep_direction: np.ndarray | None = None,
    with_motion: bool = True,
    point_cloud: np.ndarray | None = None,
    first_attempt: int = 0,
    grasps: list[Grasp] | None = None,
    seen: np.ndarray | None = None,
) -> PlanOutput:
    """World frame throughout (z up, robot base at the origin). Meshes are the registered tool and target.
    ``first_attempt``: the (grasp, key-pose variant) pair to try first (see ``PandaPlanner.plan``);
    ``grasps``: ranked grasps already sampled on these inputs (the feasibility check's), else sampled here.
    ``start_q``: the arm's start (7 or 9 joint positions, rad); ``table_z``: the table top's height (m);
    ``seen`` (K, 3): the tool's observed points (world frame), for the sampler's ranking."""
    s = (settings or KeyPoseSettings()).model_copy(update={"table_z": table_z})
    obstacles = obstacles or []
    tool_pts = surface_points(tool)
    others = obstacle_points(obstacles, point_cloud)
    t0 = time.perf_counter()

    @cache
    def plan_for(variant: int):
        """The key poses of one variant, on this call's regions, points and target (once per variant: the
        screen, the speed limits and the result all ask)."""
        return key_poses(
            task, grasp_region, tool_fn, target_fn, s, variant, sweep_direction, tool_pts, others, target
        )

    plan0 = plan_for(0)
    t1 = time.perf_counter()
    if grasps is None:
        sampler = sampler or AntipodalSampler()
        grasps = sampler.sample(
            tool,
            grasp_region.points,
            grasp_region.normals,
            [target, *obstacles],
            table_height=table_z,
            cloud=point_cloud,
            demote=grasp_demotion(task, tool_fn, s, grasp_region),
            seen=seen,
        )
    t2 = time.perf_counter()
    timings = {"key_poses": t1 - t0, "grasps": t2 - t1}
    if not grasps:
        return PlanOutput(
            task, False, [], None, [], None, 0, timings, "no collision-free grasp in the grasp region"
        )
    if not with_motion:
        ee = [(k.name, k.M @ grasps[0].T_world_ee) for k in plan0.poses]
        return PlanOutput(task, True, _kp(plan0), grasps[0], ee, None, len(grasps), timings)

    def poses(variant: int) -> list[tuple[str, np.ndarray]]:
        return [(k.name, k.M) for k in plan_for(variant).poses]

    model = panda_model()
    named = {"target": target, **{f"obstacle{i}": m for i, m in enumerate(obstacles)}}

    def recheck(traj, grasp: Grasp) -> str | None:
        """Independent re-check (own FK + FCL) of a planned trajectory; a reason if it collides."""
        inter = traj.segments[4][1] if len(traj.segments) > 4 else None
        rep = check_trajectory(
            model,
            traj,
            named,
            tool=tool,
            T_hand_tool=np.linalg.inv(grasp.T_world_ee),
            allow_tool_with=("target",),
            interaction_from=inter,
            table_z=table_z,
            finger=grasp.opening,
        )
        return (
            None if rep.collision_free else f"independent re-check found a collision: {rep.first_collision}"
        )

    res = PandaPlanner(motion).plan(
        start_q,
        tool,
        target,
        grasps,
        poses,
        obstacles,
        point_cloud=point_cloud,
        validator=recheck,
        first=first_attempt,
        table_z=table_z,
        speed_limits=lambda v: {
            k.name: float(k.constraint["max_speed"]) for k in plan_for(v).poses if "max_speed" in k.constraint
        },
        hand_clearance=lambda v: hand_clearances(plan_for(v)),
    )
    timings["motion"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    plan = plan_for(res.variant or 0)
    failure = None if res.success else res.failure_summary()
    return PlanOutput(
        task, res.success, _kp(plan), res.grasp, res.ee_poses, res, len(grasps), timings, failure
    )


def steps(traj, grasp: Grasp) -> list[dict]:
    """What a robot executes, in order: ``move`` (a trajectory segment: waypoint indices [start, end)) and
    ``gripper`` commands (``open`` to ``width`` m before the pre-grasp; ``close`` on the tool after the
    grasp segment, ``width`` = the tool's width between the contacts, m)."""
    out: list[dict] = [{"type": "gripper", "command": "open", "width": round(2 * grasp.opening, 4)}]
    for name, a, b in traj.segments:
        out.append({"type": "move", "segment": name, "start": a, "end": b})
        if name == "grasp":
            out.append({"type": "gripper", "command": "close", "width": round(float(grasp.width), 4)})
    return out


def _kp(plan) -> list[dict]:
    return [{"name": k.name, "M": k.M.tolist(), "constraint": k.constraint} for k in plan.poses]
