"""Is the chosen tool usable before any motion is planned? The closed loop's check, in this order, stopping
at the first failure (each failure has a machine-readable ``code`` and a sentence a person understands):

1. ``no_antipodal_pair`` / ``no_grasp``: the grasp region has no antipodal pair that fits the Panda's
   opening, or none of its grasps clears the table and the target (thin parts lying flat are held by the
   fingertips; see :mod:`services.planner.grasps`).
2. ``unreachable``: for no (grasp, key-pose variant) pair does every hand pose — the pre-grasp, the grasp
   and each key pose — have a collision-free IK solution with the carried tool clear of the target (before
   the interaction) and of the observed points (:class:`services.planner.motion.PairScreen`,
   the planner's own screen, over its pair order; ``reach_pairs`` pairs are IK-screened at most).
3. ``function_geometry``: the tool's function part lacks the shape the task needs, measured on its region
   of the reconstructed mesh (:class:`services.planner.config.FeasibilitySettings`).

World frame throughout (z up, robot base at the origin, table top at z = 0), metres.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from functools import cache

import numpy as np
import trimesh

from services.common.errors import InvalidInputError
from services.common.robot import HOME, MAX_OPENING, start_configuration
from services.planner.config import FeasibilitySettings, KeyPoseSettings
from services.planner.grasps import AntipodalSampler, GraspSampler
from services.planner.skills import RegionGeometry, key_poses


@dataclass
class Verdict:
    """``feasible``; on failure ``code`` and ``reason``; ``checks``: what each check measured; ``grasps``:
    the ranked grasps sampled (the planner reuses them)."""

    feasible: bool
    code: str | None = None
    reason: str | None = None
    checks: dict = field(default_factory=dict)
    grasps: list = field(default_factory=list)


def _mm(x: float) -> str:
    return f"{1000 * x:.0f} mm"


def robust_extents(points: np.ndarray, q: float = 2.0) -> np.ndarray:
    """(3,) ascending extents (m) along the principal axes, between the ``q``-th and (100 − ``q``)-th
    percentiles: a fused region's few stray points do not make a blade thick."""
    rel = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(rel, full_matrices=False)
    proj = rel @ vt.T
    return np.sort(np.percentile(proj, 100 - q, axis=0) - np.percentile(proj, q, axis=0))


def function_geometry(task: str, fn: RegionGeometry, s: FeasibilitySettings) -> tuple[str | None, dict]:
    """Why the function region's shape does not suit ``task`` (None when it does), and the measures:
    OBB extents (m, ascending) and the share of surface facing the region's own inside."""
    rel = fn.points - fn.points.mean(axis=0)
    ext = robust_extents(fn.points)
    concave = float(np.mean(np.einsum("ij,ij->i", fn.normals, rel) < 0))
    m = {"extents": [round(float(e), 4) for e in ext], "concave_share": round(concave, 3)}
    thin, mid = float(ext[0]), float(ext[1])
    if task == "cut" and thin > s.cut_max_thickness:
        return (
            f"is {_mm(thin)} thick at its thinnest: a cutting part is at most {_mm(s.cut_max_thickness)}",
            m,
        )
    if task == "lift" and thin > s.lift_max_thickness:
        return (
            f"is {_mm(thin)} thick at its thinnest: a part that goes under a handle is at most "
            f"{_mm(s.lift_max_thickness)}",
            m,
        )
    if task == "sweep" and mid < s.sweep_min_width:
        return f"is {_mm(mid)} wide: a sweeping part is at least {_mm(s.sweep_min_width)}", m
    if task == "pound" and thin < s.pound_min_thickness:
        return f"is {_mm(thin)} thin: a striking part is at least {_mm(s.pound_min_thickness)} thick", m
    if task == "pour" and concave < s.pour_min_concave:
        return (
            f"is not hollow ({concave:.0%} of its surface faces inwards; a container has at least "
            f"{s.pour_min_concave:.0%})",
            m,
        )
    return None, m


def check_feasibility(
    task: str,
    tool: trimesh.Trimesh,
    target: trimesh.Trimesh,
    grasp_region: RegionGeometry,
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    names: dict[str, str],
    point_cloud: np.ndarray | None = None,
    start_q: np.ndarray = HOME,
    table_z: float = 0.0,
    settings: FeasibilitySettings | None = None,
    key_settings: KeyPoseSettings | None = None,
    sampler: GraspSampler | None = None,
    seen: np.ndarray | None = None,
) -> Verdict:
    """The three checks of the module docstring on world-frame meshes and regions. ``names``: ``tool``,
    ``grasp_part``, ``function_part`` (for the sentences). ``seen`` (K, 3): the tool's observed points
    (world frame), for the sampler's ranking. ``start_q``: the arm's start (7 or 9 joint
    positions, rad); ``table_z``: the table top's height in the base frame (m)."""
    from services.planner.motion import (
        TABLE,
        HandClearance,
        IKScreen,
        PairScreen,
        PandaPlanner,
        ToolClearance,
        pair_order,
    )
    from services.planner.tool_use import grasp_demotion, hand_clearances, obstacle_points, surface_points

    s = settings or FeasibilitySettings()
    ks = (key_settings or KeyPoseSettings()).model_copy(update={"table_z": table_z})
    tool_name, gp, fp = (
        names.get("tool", "tool"),
        names.get("grasp_part", "grasp part"),
        names.get("function_part", "function part"),
    )
    checks: dict = {}
    ext = np.sort(np.asarray(grasp_region.obb.extents, dtype=float))
    lies = float(np.asarray(tool.vertices)[:, 2].max()) - table_z
    shape = f"its {gp} is {_mm(ext[0])} × {_mm(ext[1])} × {_mm(ext[2])}"
    sampler = sampler or AntipodalSampler()
    try:
        grasps = sampler.sample(
            tool,
            grasp_region.points,
            grasp_region.normals,
            [target],
            table_height=table_z,
            cloud=point_cloud,
            demote=grasp_demotion(task, tool_fn, ks, grasp_region),
            seen=seen,
        )
    except InvalidInputError:
        checks["grasp"] = {"grasps": 0, "antipodal_pairs": 0}
        return Verdict(
            False,
            "no_antipodal_pair",
            f"the {tool_name} cannot be held: {shape} and no two opposite faces of it fit the Panda's "
            f"{_mm(MAX_OPENING)} opening",
            checks,
        )
    checks["grasp"] = {"grasps": len(grasps)}
    if not grasps:
        return Verdict(
            False,
            "no_grasp",
            f"the {tool_name} lies {_mm(lies)} high and {shape}: no parallel-jaw grasp of it clears the "
            "table and the target",
            checks,
        )
    planner = PandaPlanner()
    ik = IKScreen(planner.world(None, target, [], point_cloud, TABLE, table_z), start_configuration(start_q))
    # The planner's own key-pose inputs (services.planner.tool_use), so a pair index means the same there.
    tool_pts, others = surface_points(tool), obstacle_points([], point_cloud)

    @cache
    def plan_for(variant: int):
        return key_poses(task, grasp_region, tool_fn, target_fn, ks, variant, None, tool_pts, others, target)

    def motions(variant: int) -> list[tuple[str, np.ndarray]]:
        return [(kp.name, kp.M) for kp in plan_for(variant).poses]

    clear = ToolClearance(tool, target, [], point_cloud)
    hand = (HandClearance(target), lambda v: hand_clearances(plan_for(v)))
    screen = PairScreen(motions, tool_pts, ik, table_z, planner.cfg.pregrasp_distance, clear, hand)
    order = pair_order(len(grasps), planner.cfg.variants, planner.cfg.max_attempts)
    why: Counter = Counter()
    reached, k = None, 0  # k: pairs IK-screened (the costly part; the table and reach tests are not counted)
    for index, (gi, variant) in enumerate(order):
        if k >= s.reach_pairs:
            break
        try:
            if screen.motions(variant) is None:
                continue
        except InvalidInputError as exc:
            return Verdict(False, "function_geometry", f"no key poses: {exc}", checks, grasps)
        if (bad := screen(grasps[gi], variant, use_ik=False)) is None:
            k += 1
            bad = screen(grasps[gi], variant)
        if bad is None:
            reached = {"pair": index, "grasp": gi, "variant": variant}
            break
        why[bad] += 1
    checks["reach"] = {"pairs_tried": k, **(reached or {})}
    if reached is None:
        (pose, r), _ = why.most_common(1)[0]
        checks["reach"]["first_failure"] = {"pose": pose, "reason": r}
        return Verdict(
            False,
            "unreachable",
            f"no grasp of the {tool_name}'s {gp} lets the Panda reach the {pose} pose: {r}",
            checks,
            grasps,
        )
    problem, measures = function_geometry(task, tool_fn, s)
    checks["function_geometry"] = measures
    if problem is not None:
        return Verdict(False, "function_geometry", f"the {tool_name}'s {fp} {problem}", checks, grasps)
    return Verdict(True, checks=checks, grasps=grasps)
