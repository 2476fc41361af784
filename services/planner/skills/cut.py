"""Cut (paper appendix): the blade's cutting vector pushed down through the target."""

from __future__ import annotations

import numpy as np

from services.planner.config import KeyPoseSettings
from services.planner.skills import skill
from services.planner.skills.base import (
    KeyPose,
    KeyPosePlan,
    RegionGeometry,
    SkillInput,
    align_with_opposite,
    motion,
    sign,
)


def cutting_vector(tool_fn: RegionGeometry, variant: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction): from the OBB centre, perpendicular to the shortest edge — along the middle
    axis (the blade's width). Sign: towards world −z for variant 0 (ties → +x), flipped by variant bit 2."""
    obb = tool_fn.obb
    d = obb.rotation[:, 1].copy()
    key = -d[2] if abs(d[2]) > 1e-6 else d[0]
    if key < 0:
        d = -d
    return obb.center, d * sign(variant, 2)


def cut(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
    grasp: RegionGeometry | None = None,
) -> KeyPosePlan:
    """Pre-cut: cutting vector opposite the target normal (variants 8, 16, … take a whole target's sides),
    ``cut_offset`` above it; post: ``cut_depth`` in —
    at most 70 % of the function region's extent along the cutting vector, so the blade, not the hand
    behind it, enters the target."""
    o, v = cutting_vector(tool_fn, variant)
    normals = target_fn.approach_normals()  # from above first; a whole object also from its sides
    nB = normals[(variant // 8) % len(normals)]
    R = align_with_opposite(v, nB, variant)
    top = float((target_fn.points @ nB).max())
    low = float((((tool_fn.points - o) @ R.T) @ nB).min())
    base = target_fn.centroid - (target_fn.centroid @ nB) * nB
    depth = min(s.cut_depth, 0.7 * float(np.ptp((tool_fn.points - o) @ v)))
    if grasp is not None:  # slide along the blade so the grasp (the hand) is beyond the target's rim
        g = R @ (grasp.centroid - o)
        g_h = g - (g @ nB) * nB
        if np.linalg.norm(g_h) > 1e-6:
            u = g_h / np.linalg.norm(g_h)
            rel = target_fn.points - target_fn.centroid
            radius = float(np.linalg.norm(rel - np.outer(rel @ nB, nB), axis=1).max())
            half = float(np.ptp((tool_fn.points - o) @ tool_fn.obb.rotation[:, 0])) / 2
            shift = min(max(0.0, radius + 0.04 - float(np.linalg.norm(g_h))), max(0.0, radius + half - 0.02))
            base = base + shift * u
    pre = motion(R, o, base + (top + s.cut_offset - low) * nB)
    post = motion(R, o, base + (top - depth - low) * nB)
    c = {"cutting_vector": (R @ v).tolist(), "target_normal": nB.tolist(), "depth": depth}
    return KeyPosePlan(
        "cut",
        [
            KeyPose("pre-cut", pre, {**c, "gap": s.cut_offset}),
            KeyPose("post-cut", post, {**c, "gap": -depth}),
        ],
        variant,
        {"cutting_vector": {"origin": o.tolist(), "direction": v.tolist()}},
    )


@skill("cut")
def plan(inp: SkillInput) -> KeyPosePlan:
    return cut(inp.tool_fn, inp.target_fn, inp.settings, inp.variant, inp.grasp)
