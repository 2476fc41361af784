"""The planner service's stages: the closed loop's feasibility check of the chosen tool (grasp, reach,
function-part geometry) and the plan — key poses, grasps and a Panda trajectory from the three world-frame
regions.

Both need the camera pose (world frame: the Panda's base at the origin, z up). They start from the request's
``robot`` state (joints, default home; table height, default z = 0, or estimated from the depth image).
Without a pose, or for task types without key-pose definitions, nothing is checked and the job gets a
warning and no plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from services.common.camera import transform_points
from services.common.observation import load_observation
from services.common.stage_io import FeasibilityOut, FuseOut, PlanOut, RegisterOut, SelectOut, State
from services.common.vocab import REGIONS
from services.planner.table import RobotState, estimate_table, robot_state


@dataclass
class _Inputs:
    """The world-frame inputs of both planner stages (see :func:`_inputs`)."""

    task: str
    tool: trimesh.Trimesh
    target: trimesh.Trimesh
    regions: dict
    cloud: np.ndarray
    names: dict
    robot: RobotState
    seen: np.ndarray  # (K, 3) the tool's own observed points, world frame

    def geometry(self) -> tuple:
        """(task, tool, target, grasp region, tool function region, target function region): the leading
        arguments of ``check_feasibility`` and ``plan_tool_use``."""
        r = self.regions
        return self.task, self.tool, self.target, r["tool_grasp"], r["tool_function"], r["target_function"]


_GEOMETRY: dict[str, object] = {}  # region artifact id → RegionGeometry (feasibility and plan share them)


def _region_geometry(artifacts, data_id: str):
    """The world-frame ``RegionGeometry`` of a fused region's ``.npz`` (its OBB costs ~0.2 s), computed once
    per process for an artifact id (ids are content hashes: the same id is the same region)."""
    from services.planner.skills import RegionGeometry

    if data_id not in _GEOMETRY:
        if len(_GEOMETRY) >= 32:
            _GEOMETRY.clear()
        a = artifacts.get_arrays(data_id)
        g = RegionGeometry.from_points(a["points_world"], a["normals_world"])
        g.points.flags.writeable = g.normals.flags.writeable = False  # shared: nobody may change it
        _GEOMETRY[data_id] = g
    return _GEOMETRY[data_id]


def _inputs(ctx, state: State) -> _Inputs | str:
    """World-frame meshes, regions and the other objects' points, or why there is nothing to plan."""
    from services.planner.skills import skills

    sel = SelectOut.of(state).selection
    task = sel.task_type
    fused = FuseOut.items(state)
    planned = tuple(skills())
    if task not in planned:
        return f"key poses are defined for {planned}, not {task!r}"
    if set(fused) != set(REGIONS):
        return f"regions {sorted(set(REGIONS) - set(fused))} missing"
    obs = load_observation(ctx.artifacts, state)
    if obs.T_world_camera is None:
        return "the request has no camera pose (T_world_camera)"
    T = obs.T_world_camera
    reg = RegisterOut.items(state)

    def world_mesh(role: str) -> trimesh.Trimesh:
        m = ctx.artifacts.get_arrays(reg[role].mesh)
        return trimesh.Trimesh(transform_points(T, m["vertices"]), m["faces"], process=False)

    geo = {key: _region_geometry(ctx.artifacts, fused[key].data) for key in REGIONS}
    order = obs.objects.order
    others = [obs.masks[i] for i, n in enumerate(order) if n not in (sel.tool, sel.target)]
    cloud = transform_points(T, obs.points[np.logical_or.reduce(others)]) if others else np.zeros((0, 3))
    cloud = cloud[np.isfinite(cloud).all(axis=1)]
    seen = transform_points(T, obs.points[obs.mask(sel.tool)]) if sel.tool in order else np.zeros((0, 3))
    seen = seen[np.isfinite(seen).all(axis=1)]
    robot = state.request.get("robot")
    estimate = None
    if (robot or {}).get("table") == "estimate":
        objects = np.logical_or.reduce(obs.masks)
        R, t = T[:3, :3], T[:3, 3]
        estimate = estimate_table(
            obs.points[~objects] @ R.T + t, obs.normals[~objects] @ R.T, obs.points[objects] @ R.T + t
        )
    rs = robot_state(robot, estimate)
    if isinstance(rs, str):
        return rs
    names = {"tool": sel.tool, "grasp_part": sel.grasp_part, "function_part": sel.function_part}
    return _Inputs(task, world_mesh("tool"), world_mesh("target"), geo, cloud[::4], names, rs, seen[::2])


def feasibility(ctx, state: State, item: str | None) -> dict:
    """The closed loop's check of the chosen tool (grasp, reach, function-part geometry) before planning;
    ``feasible`` None (the reason says why) when there is nothing to check against."""
    from services.planner.config import RECONSTRUCTED_GRASPS
    from services.planner.feasibility import check_feasibility
    from services.planner.grasps import AntipodalSampler, grasps_to_arrays

    inp = _inputs(ctx, state)
    if isinstance(inp, str):
        return FeasibilityOut(feasible=None, reason=f"not checked: {inp}").dump()
    v = check_feasibility(
        *inp.geometry(),
        inp.names,
        point_cloud=inp.cloud,
        start_q=inp.robot.start_q,
        table_z=inp.robot.table_z,
        sampler=AntipodalSampler(RECONSTRUCTED_GRASPS),
        seen=inp.seen,
    )
    stored = ctx.artifacts.put_arrays(**grasps_to_arrays(v.grasps)) if v.grasps else None
    return FeasibilityOut(
        feasible=v.feasible, code=v.code, reason=v.reason, checks=v.checks, grasps=stored
    ).dump()


def _from_check(ctx, state: State) -> tuple[int, list | None]:
    """What the feasibility check leaves the planner: the attempt index of the (grasp, variant) pair it found
    reachable (0: none) and the grasps it sampled on the same inputs (None: sample again)."""
    from services.planner.grasps import grasps_from_arrays

    f = FeasibilityOut.maybe(state)
    if f is None:
        return 0, None
    first = int((f.checks.get("reach") or {}).get("pair", 0))  # an index in motion.pair_order
    return first, grasps_from_arrays(ctx.artifacts.get_arrays(f.grasps)) if f.grasps else None


def plan(ctx, state: State, item: str | None) -> dict:
    from services.planner.config import RECONSTRUCTED_GRASPS, MotionSettings
    from services.planner.grasps import AntipodalSampler
    from services.planner.tool_use import plan_tool_use

    inp = _inputs(ctx, state)
    if isinstance(inp, str):
        return PlanOut(plan=None, warnings=[f"no motion plan: {inp}"]).dump()
    timeout = float(state.options.get("plan_timeout", 20.0))
    first, grasps = _from_check(ctx, state)
    out = plan_tool_use(
        *inp.geometry(),
        motion=MotionSettings(timeout=timeout),
        point_cloud=inp.cloud,
        first_attempt=first,
        grasps=grasps,
        sampler=AntipodalSampler(RECONSTRUCTED_GRASPS),  # the meshes are reconstructions: open wider
        start_q=inp.robot.start_q,
        table_z=inp.robot.table_z,
        seen=inp.seen,
    )
    warnings = [] if out.success else [f"planning failed: {out.failure}"]
    return PlanOut(plan={**out.to_dict(), "robot": inp.robot.describe()}, warnings=warnings).dump()
