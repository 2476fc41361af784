"""The planning stage as one function: key poses + grasps + a Panda trajectory for a tool-use task."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import trimesh

from services.common.robot import HOME
from services.planner.check import PandaModel, check_trajectory
from services.planner.config import KeyPoseSettings, MotionSettings
from services.planner.grasps import AntipodalSampler, Grasp, GraspSampler
from services.planner.motion import MotionResult, PandaPlanner
from services.planner.skills import RegionGeometry, key_poses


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
        traj = self.motion.trajectory if self.motion and self.motion.trajectory else None
        return {
            "task": self.task,
            "success": self.success,
            "failure": self.failure,
            "key_poses": self.key_poses,
            "grasp": None
            if self.grasp is None
            else {
                "T_world_ee": self.grasp.T_world_ee.tolist(),
                "width": self.grasp.width,
                "opening": self.grasp.opening,
                "score": self.grasp.score,
            },
            "ee_poses": [{"name": n, "T_world_ee": T.tolist()} for n, T in self.ee_poses],
            "trajectory": None if traj is None else traj.to_dict(),
            "attempt_failures": [] if self.motion is None else self.motion.failures,
            "n_grasps": self.n_grasps,
            "timings": self.timings,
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
    settings: KeyPoseSettings | None = None,
    sampler: GraspSampler | None = None,
    motion: MotionSettings | None = None,
    sweep_direction: np.ndarray | None = None,
    with_motion: bool = True,
    point_cloud: np.ndarray | None = None,
    first_attempt: int = 0,
    grasps: list[Grasp] | None = None,
) -> PlanOutput:
    """World frame throughout (z up, robot base at the origin). Meshes are the registered tool and target.
    ``first_attempt``: the (grasp, key-pose variant) pair to try first (see ``PandaPlanner.plan``);
    ``grasps``: ranked grasps already sampled on these inputs (the feasibility check's), else sampled here."""
    s = settings or KeyPoseSettings()
    obstacles = obstacles or []
    tool_pts = np.asarray(tool.vertices, dtype=np.float64)
    t0 = time.perf_counter()
    plan0 = key_poses(task, grasp_region, tool_fn, target_fn, s, 0, sweep_direction, tool_pts)
    t1 = time.perf_counter()
    if grasps is None:
        sampler = sampler or AntipodalSampler()
        grasps = sampler.sample(tool, grasp_region.points, grasp_region.normals, [target, *obstacles])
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
        return [
            (k.name, k.M)
            for k in key_poses(
                task, grasp_region, tool_fn, target_fn, s, variant, sweep_direction, tool_pts
            ).poses
        ]

    model = PandaModel()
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
    )
    timings["motion"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    plan = key_poses(task, grasp_region, tool_fn, target_fn, s, res.variant or 0, sweep_direction, tool_pts)
    failure = None if res.success else "; ".join(f"{f['step']}: {f['reason']}" for f in res.failures[-3:])
    return PlanOutput(
        task, res.success, _kp(plan), res.grasp, res.ee_poses, res, len(grasps), timings, failure
    )


def _kp(plan) -> list[dict]:
    return [{"name": k.name, "M": k.M.tolist(), "constraint": k.constraint} for k in plan.poses]
