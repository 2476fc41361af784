"""The planner service's stage: key poses, grasps and a Panda trajectory from the three world-frame regions.

Needs the camera pose (world frame: the Panda's base at the origin, z up, table top at z = 0); without it,
or for task types without key-pose definitions, the job gets a warning and no plan.
"""

from __future__ import annotations

import numpy as np
import trimesh

from services.common.camera import transform_points
from services.common.observation import load_observation
from services.common.stage_io import FuseOut, PlanOut, RegisterOut, SelectOut, State
from services.common.vocab import REGIONS


def plan(ctx, state: State, item: str | None) -> dict:
    from services.planner.config import MotionSettings
    from services.planner.skills import RegionGeometry, skills
    from services.planner.tool_use import plan_tool_use

    sel = SelectOut.of(state).selection
    task = sel.task_type
    fused = FuseOut.items(state)
    planned = tuple(skills())
    if task not in planned:
        return PlanOut(
            plan=None, warnings=[f"no motion plan: key poses are defined for {planned}, not {task!r}"]
        ).dump()
    if set(fused) != set(REGIONS):
        return PlanOut(
            plan=None, warnings=[f"no motion plan: regions {sorted(set(REGIONS) - set(fused))} missing"]
        ).dump()
    obs = load_observation(ctx.artifacts, state)
    if obs.T_world_camera is None:
        return PlanOut(
            plan=None, warnings=["no motion plan: the request has no camera pose (T_world_camera)"]
        ).dump()
    T = obs.T_world_camera
    reg = RegisterOut.items(state)

    def world_mesh(role: str) -> trimesh.Trimesh:
        m = ctx.artifacts.get_arrays(reg[role].mesh)
        return trimesh.Trimesh(transform_points(T, m["vertices"]), m["faces"], process=False)

    geo = {}
    for key in REGIONS:
        a = ctx.artifacts.get_arrays(fused[key].data)
        geo[key] = RegionGeometry.from_points(a["points_world"], a["normals_world"])
    order = obs.objects.order
    others = [obs.masks[i] for i, n in enumerate(order) if n not in (sel.tool, sel.target)]
    cloud = transform_points(T, obs.points[np.logical_or.reduce(others)]) if others else np.zeros((0, 3))
    cloud = cloud[np.isfinite(cloud).all(axis=1)]
    timeout = float(state.options.get("plan_timeout", 20.0))
    out = plan_tool_use(
        task,
        world_mesh("tool"),
        world_mesh("target"),
        geo["tool_grasp"],
        geo["tool_function"],
        geo["target_function"],
        motion=MotionSettings(timeout=timeout),
        point_cloud=cloud[::4],
    )
    warnings = [] if out.success else [f"planning failed: {out.failure}"]
    return PlanOut(plan=out.to_dict(), warnings=warnings).dump()
