"""Sweep (paper appendix): push the target along the table with the tool's flat part."""

from __future__ import annotations

import numpy as np

from services.common.errors import InvalidInputError
from services.planner.config import KeyPoseSettings
from services.planner.skills import skill
from services.planner.skills.base import (
    UP,
    KeyPose,
    KeyPosePlan,
    RegionGeometry,
    SkillInput,
    align_with_opposite,
    motion,
    pick,
    shift,
)


def sweep_normal(
    target_fn: RegionGeometry, direction: np.ndarray, variant: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """(point, normal) on the target region whose normal best faces against the sweep ``direction`` (the side
    the tool pushes); variants take the next best points."""
    score = target_fn.normals @ -direction
    order = np.argsort(-score, kind="stable")
    i = order[min(variant // 8, len(order) - 1) * max(1, len(order) // 20)]
    n = target_fn.normals[i]
    return target_fn.points[i], n / np.linalg.norm(n)


def sweep(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    direction: np.ndarray = np.array([0.0, 1.0, 0.0]),
    variant: int = 0,
    grasp: RegionGeometry | None = None,
    tool_points: np.ndarray | None = None,
) -> KeyPosePlan:
    """Pre-sweep: tool function normal opposite the sampled target normal, ``sweep_offset`` away from it;
    post-sweep: ``sweep_distance`` along the (horizontal) sweep direction. Default direction: the robot's
    left (+y). With ``tool_points`` (the whole tool, world) the poses are raised so the tool clears the table
    by ``table_clearance``.

    A variant whose function part would pass over the target (its lowest point in the target's top quarter
    or above, once the tool is raised clear of the table) gives way to the next of up to 8 variants that
    does not; when none does, the variant is kept as it is."""
    first = _sweep_once(tool_fn, target_fn, s, direction, variant, grasp, tool_points)
    plan = first
    for k in range(1, 8):
        if plan.vectors["reaches_target"]:
            return plan
        plan = _sweep_once(tool_fn, target_fn, s, direction, variant + k, grasp, tool_points)
    return plan if plan.vectors["reaches_target"] else first


def _sweep_once(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    direction: np.ndarray,
    variant: int,
    grasp: RegionGeometry | None,
    tool_points: np.ndarray | None,
) -> KeyPosePlan:
    d = np.asarray(direction, dtype=np.float64) * [1.0, 1.0, 0.0]
    if np.linalg.norm(d) < 1e-9:
        raise InvalidInputError("sweep_direction", "must have a horizontal component")
    d /= np.linalg.norm(d)
    lever = None if grasp is None else tool_fn.centroid - grasp.centroid
    nA, rest = pick(tool_fn.face_normals(lever, toward=d), variant)
    p, ns = sweep_normal(target_fn, d, rest)
    R = align_with_opposite(nA, ns, rest)
    cA = tool_fn.centroid
    reach = float((((tool_fn.points - cA) @ R.T) @ ns).min())  # tool surface closest to the target, along ns
    pre = motion(R, cA, p + (s.sweep_offset - reach) * ns)
    if tool_points is not None:  # the whole tool slides over the table, never into it
        low = float((tool_points @ pre[:3, :3].T + pre[:3, 3])[:, 2].min())
        if low < s.table_z + s.table_clearance:
            pre = shift(pre, (s.table_z + s.table_clearance - low) * UP)
    post = shift(pre, s.sweep_distance * d)
    low_fn = float((tool_fn.points @ pre[:3, :3].T + pre[:3, 3])[:, 2].min())
    z0, z1 = float(target_fn.points[:, 2].min()), float(target_fn.points[:, 2].max())
    below = z1 - 0.25 * (z1 - z0)  # the function part must reach the target's lower three quarters
    con = {
        "tool_normal": (R @ nA).tolist(),
        "target_normal": ns.tolist(),
        "direction": d.tolist(),
        "tool_face_normal": nA.tolist(),
    }
    return KeyPosePlan(
        "sweep",
        [
            KeyPose("pre-sweep", pre, {**con, "gap": s.sweep_offset}),
            KeyPose("post-sweep", post, {**con, "moved": s.sweep_distance}),
        ],
        variant,
        {"target_point": p.tolist(), "reaches_target": bool(low_fn <= below)},
    )


@skill("sweep")
def plan(inp: SkillInput) -> KeyPosePlan:
    d = np.array([0.0, 1.0, 0.0]) if inp.sweep_direction is None else inp.sweep_direction
    return sweep(inp.tool_fn, inp.target_fn, inp.settings, d, inp.variant, inp.grasp, inp.tool_points)
