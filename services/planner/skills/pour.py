"""Pour (paper appendix): hold the spout above the target's rim and tilt.

One departure from the appendix: the pour direction is not the spout's shortest OBB axis but the direction
from the whole tool's centroid to the spout's centroid. On reconstructed regions the spout's OBB axes were
45–93° off on 10 of 15 pipeline pour scenes (a rim band smeared down the wall, a spout extruded to the table),
tipping mugs sideways instead of over; centroids are robust to that noise, and for an upright vessel the
direction still points out of its opening (a mug's: up and away from the handle).
"""

from __future__ import annotations

import contextlib

import numpy as np

from services.planner.config import KeyPoseSettings
from services.planner.skills import skill
from services.planner.skills.base import (
    UP,
    KeyPose,
    KeyPosePlan,
    RegionGeometry,
    SkillInput,
    about,
    motion,
    rotation_between,
    spin,
)


def pour_region(tool_fn: RegionGeometry, grasp: RegionGeometry, fraction: float) -> RegionGeometry:
    """The spout / end-cap: the ``fraction`` of function-region points farthest from the grasp region,
    along the grasp → function direction. Computed once per region, grasp and fraction (every key-pose
    variant asks again)."""
    key = ("spout", fraction, *np.round(grasp.centroid, 9))
    return tool_fn.memo(key, lambda: _spout(tool_fn, grasp, fraction))


def _spout(tool_fn: RegionGeometry, grasp: RegionGeometry, fraction: float) -> RegionGeometry:
    axis = tool_fn.centroid - grasp.centroid
    if np.linalg.norm(axis) < 1e-9:
        axis = tool_fn.obb.rotation[:, 0]
    axis = axis / np.linalg.norm(axis)
    proj = tool_fn.points @ axis
    keep = proj >= np.quantile(proj, 1.0 - fraction)
    return RegionGeometry.from_points(tool_fn.points[keep], tool_fn.normals[keep])


def pour_direction(
    spout: RegionGeometry,
    grasp: RegionGeometry,
    tool_fn: RegionGeometry,
    tool_points: np.ndarray | None = None,
) -> np.ndarray:
    """Unit (3,) world direction in which the spout opens: from the whole tool's centroid (``tool_points``, or
    the grasp and function regions together) to the spout's centroid."""
    body = (
        np.asarray(tool_points, dtype=np.float64)
        if tool_points is not None and len(tool_points)
        else np.concatenate([grasp.points, tool_fn.points])
    )
    d = spout.centroid - body.mean(axis=0)
    if np.linalg.norm(d) < 1e-6:
        d = spout.obb.rotation[:, 2] * (1.0 if spout.obb.rotation[2, 2] >= 0 else -1.0)
    return d / np.linalg.norm(d)


def neck_ratio(spout: RegionGeometry, direction: np.ndarray, tool_points: np.ndarray) -> float:
    """How narrow the vessel's opening is: the spout's radius about the pour axis (the line through its
    centroid along the unit ``direction``; 98th percentile of its points' distances) over the whole tool's
    (median distance of ``tool_points`` (N, 3), world frame, m / m). On the scene kit's ground truth a
    bottle measures 0.51-0.52, a mug 0.80 (its handle is off the axis), a cup 1.2, pans, ladles and scoops
    over 1.5 (their axes run sideways)."""
    d = np.asarray(direction, dtype=np.float64)
    c = spout.centroid

    def radial(P: np.ndarray) -> np.ndarray:
        Q = np.asarray(P, dtype=np.float64) - c
        return np.linalg.norm(Q - np.outer(Q @ d, d), axis=1)

    body = float(np.median(radial(tool_points)))
    return float(np.percentile(radial(spout.points), 98)) / body if body > 1e-9 else 1.0


def pour(
    tool_fn: RegionGeometry,
    grasp: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
    tool_points: np.ndarray | None = None,
) -> KeyPosePlan:
    """Receiving rim circle on the target; pour direction from :func:`pour_direction` (``tool_points``: the
    whole tool, (N, 3) world); pour point the spout's lip, its point lowest at the post-pour pose
    (``variant`` takes the next lowest). Pre-pour: pour point ``pour_height`` above the rim at
    ``pour_lateral`` × radius from its centre (on the side towards the tool), pour direction tilted
    ``pre_pour_tilt_deg`` below horizontal towards the rim centre, the vessel's opening (world up as it stood)
    turned at most ``pre_pour_max_turn_deg``; post-pour: same point, tilted ``post_pour_tilt_deg``, the
    opening's turn kept within [``pour_empty_tilt_deg``, ``pour_max_turn_deg``] (``pour_reach_turn_deg`` in
    half the variants, unless :func:`neck_ratio` is under ``pour_narrow_neck``). World frame, metres."""
    rim_top = float(target_fn.points[:, 2].max())
    lo, hi = target_fn.points[:, :2].min(0), target_fn.points[:, :2].max(0)
    centre = np.array([*(lo + hi) / 2, rim_top])
    radius = float((hi - lo).max()) / 2
    spout = pour_region(tool_fn, grasp, s.pour_tip_fraction)
    out_dir = pour_direction(spout, grasp, tool_fn, tool_points)
    # Approach side: from the tool's current side of the target, horizontally.
    side = (tool_fn.centroid - centre) * [1.0, 1.0, 0.0]
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([-1.0, 0.0, 0.0])
    side = about(UP, spin(variant)) @ side
    height = float(np.clip(s.pour_height_radii * radius, s.pour_min_height, s.pour_height))
    place = centre + s.pour_lateral * radius * side + height * UP
    toward = -side  # horizontal, towards the rim centre

    # The pour direction yawed to face the rim centre, its elevation, and the axis that tips it down: the
    # same for both key poses.
    horiz = out_dir * [1.0, 1.0, 0.0]
    yaw = (
        rotation_between(horiz / np.linalg.norm(horiz), toward) if np.linalg.norm(horiz) > 1e-6 else np.eye(3)
    )
    elev = np.arcsin(np.clip((yaw @ out_dir)[2], -1, 1))
    axis = np.cross(UP, toward)

    def oriented(tilt_deg: float, least_deg: float, most_deg: float) -> np.ndarray:
        # Positive rotation about UP×toward tips down; world up (the standing vessel's opening) turns by the
        # whole angle, kept within [least_deg, most_deg].
        turn = np.clip(elev + np.radians(tilt_deg), np.radians(least_deg), np.radians(most_deg))
        return about(axis, float(turn)) @ yaw

    # Variants: 8 approach sides (``spin``) at the full turn, the same at the reach turn (a cup turned
    # upside down over a small target puts the arm's wrist on it), then the next lip points. A narrow-necked
    # vessel (a bottle) keeps its content in the shoulder at the reach turn: it has the full turn only.
    reach = s.pour_reach_turn_deg
    if (
        tool_points is not None
        and len(tool_points)
        and neck_ratio(spout, out_dir, tool_points) < s.pour_narrow_neck
    ):
        reach = s.pour_max_turn_deg
    most = s.pour_max_turn_deg if (variant // 8) % 2 == 0 else min(reach, s.pour_max_turn_deg)
    R_pre = oriented(s.pre_pour_tilt_deg, 0.0, s.pre_pour_max_turn_deg)
    R_post = oriented(s.post_pour_tilt_deg, min(s.pour_empty_tilt_deg, most), most)
    # The pour point is the lip: the spout points lowest once tipped to the post-pour pose, where the
    # content leaves the vessel (on the far side of the spout from the grasp: the tip turns away from it).
    # The spout point farthest from the grasp is not the lip of a vessel whose pour direction is near its
    # axis (a cup held by its sleeve, a bottle): any point around the rim is as far.
    low = np.argsort(spout.points @ R_post[2], kind="stable")
    pour_pt = spout.points[low[min(variant // 16, len(low) - 1)]]
    pre = motion(R_pre, pour_pt, place)
    post = motion(R_post, pour_pt, place)
    rim = {"centre": centre.tolist(), "radius": radius}
    return KeyPosePlan(
        "pour",
        [
            KeyPose(
                "pre-pour",
                pre,
                {
                    "tilt_deg": s.pre_pour_tilt_deg,
                    "pour_direction": (R_pre @ out_dir).tolist(),
                    "height": height,
                },
            ),
            KeyPose(
                "post-pour",
                post,
                {
                    "tilt_deg": s.post_pour_tilt_deg,
                    "pour_direction": (R_post @ out_dir).tolist(),
                    "height": height,
                },
            ),
        ],
        variant,
        {"rim": rim, "pour_point": pour_pt.tolist(), "pour_direction": out_dir.tolist()},
    )


def opening_grid(opening: RegionGeometry, cell: float = 0.005) -> tuple[np.ndarray, float]:
    """(cells (K, 2), top): the centres of a ``cell`` grid over the xy convex hull of the ``opening``
    region's points (its bounding box when the hull is flat) and the region's highest z, world frame (m)."""
    from scipy.spatial import Delaunay, QhullError

    xy = opening.points[:, :2]
    lo, hi = xy.min(0), xy.max(0)
    gx, gy = (np.arange(lo[i] + cell / 2, hi[i], cell) for i in range(2))
    grid = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
    with contextlib.suppress(QhullError):
        grid = grid[Delaunay(xy).find_simplex(grid) >= 0]
    return grid, float(opening.points[:, 2].max())


def opening_cover(
    hand_points: np.ndarray, opening: RegionGeometry, height: float, cell: float = 0.005
) -> float:
    """Share (0–1) of the opening's footprint that the hand lies over: the cells of :func:`opening_grid`
    (the vessel standing, as it is grasped) with a hand point within ``height`` above the opening's top
    within a cell of them in xy. A palm over a mug's mouth (a grasp from above on a handle next to the rim)
    is a lid once the mug is tipped: the content pours onto it and stays. ``hand_points`` (N, 3) and the
    region: world frame, metres. The grid is computed once per region and cell."""
    from scipy.spatial import cKDTree

    grid, top = opening.memo(("opening_grid", cell), lambda: opening_grid(opening, cell))
    H = np.asarray(hand_points, dtype=np.float64)
    H = H[(H[:, 2] >= top - cell) & (H[:, 2] <= top + height)]
    if not len(H) or not len(grid):
        return 0.0
    d, _ = cKDTree(H[:, :2]).query(grid, distance_upper_bound=cell)
    return float(np.isfinite(d).mean())


@skill("pour")
def plan(inp: SkillInput) -> KeyPosePlan:
    return pour(inp.tool_fn, inp.grasp, inp.target_fn, inp.settings, inp.variant, inp.tool_points)
