"""The planner service's stage: key poses, grasps and a Panda trajectory from the three world-frame regions.

Needs the camera pose (world frame: the Panda's base at the origin, z up, table top at z = 0); without it,
or for task types without key-pose definitions, the job gets a warning and no plan.
"""

from __future__ import annotations

import numpy as np
import trimesh

from services.common.camera import transform_points
from services.common.geometry import point_map
from services.common.observation import load_observation
from services.common.vocab import REGIONS


def plan(ctx, state, item: str | None) -> dict:
    from services.planner.core import PLANNED_TASKS, plan_tool_use
    from services.planner.keyposes import RegionGeometry
    from services.planner.motion import MotionConfig

    task = state.out("select")["selection"]["task_type"]
    fused = state.items("fuse")
    if task not in PLANNED_TASKS:
        return {
            "plan": None,
            "warnings": [f"no motion plan: key poses are defined for {PLANNED_TASKS}, not {task!r}"],
        }
    if set(fused) != set(REGIONS):
        return {
            "plan": None,
            "warnings": [f"no motion plan: regions {sorted(set(REGIONS) - set(fused))} missing"],
        }
    obs = load_observation(ctx.artifacts, state)
    if obs.T_world_camera is None:
        return {"plan": None, "warnings": ["no motion plan: the request has no camera pose (T_world_camera)"]}
    T = obs.T_world_camera
    reg = state.items("register")

    def world_mesh(role: str) -> trimesh.Trimesh:
        m = ctx.artifacts.get_arrays(reg[role]["mesh"])
        return trimesh.Trimesh(transform_points(T, m["vertices"]), m["faces"], process=False)

    geo = {}
    for key in REGIONS:
        a = ctx.artifacts.get_arrays(fused[key]["data"])
        geo[key] = RegionGeometry.from_points(a["points_world"], a["normals_world"])
    seg = state.out("segment_objects")
    masks = ctx.artifacts.get_arrays(seg["masks"])["masks"]
    sel = state.out("select")["selection"]
    pm = point_map(obs.depth, obs.intrinsics)
    others = [masks[i] for i, n in enumerate(seg["order"]) if n not in (sel["tool"], sel["target"])]
    cloud = transform_points(T, pm[np.logical_or.reduce(others)]) if others else np.zeros((0, 3))
    cloud = cloud[np.isfinite(cloud).all(axis=1)]
    timeout = float(state.options.get("plan_timeout", 20.0))
    out = plan_tool_use(
        task,
        world_mesh("tool"),
        world_mesh("target"),
        geo["tool_grasp"],
        geo["tool_function"],
        geo["target_function"],
        motion=MotionConfig(timeout=timeout),
        point_cloud=cloud[::4],
    )
    d = out.to_dict()
    warnings = [] if out.success else [f"planning failed: {out.failure}"]
    return {"plan": d, "warnings": warnings}
