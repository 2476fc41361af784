"""Pound (paper appendix): strike the target's function part with the tool's striking face."""

from __future__ import annotations

from services.planner.config import KeyPoseSettings
from services.planner.skills import skill
from services.planner.skills.base import (
    KeyPose,
    KeyPosePlan,
    RegionGeometry,
    SkillInput,
    align_with_opposite,
    motion,
    pick,
)


def pound(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
    grasp: RegionGeometry | None = None,
) -> KeyPosePlan:
    """Pre-pound: tool function normal opposite the target's, regions ``pound_offset`` apart; post: in contact
    (the paper) and ``pound_depth`` further, as a strike follows through (0: exactly touching).
    The tool's striking face is a candidate from :meth:`RegionGeometry.face_normals` (variant-enumerated)."""
    lever = None if grasp is None else tool_fn.centroid - grasp.centroid
    nB = target_fn.normal()
    nA, rest = pick(tool_fn.face_normals(lever, toward=-nB), variant)
    R = align_with_opposite(nA, nB, rest)
    cA = tool_fn.centroid
    top = float((target_fn.points @ nB).max())  # the target surface, along its normal
    rotated = (tool_fn.points - cA) @ R.T
    low = float((rotated @ nB).min())  # tool surface lowest point along nB, relative to its centroid
    base = target_fn.centroid - (target_fn.centroid @ nB) * nB  # in-plane position: over the target centroid
    pre = motion(R, cA, base + (top + s.pound_offset - low) * nB)
    post = motion(R, cA, base + (top - s.pound_depth - low) * nB)
    c = {"tool_normal": (R @ nA).tolist(), "target_normal": nB.tolist(), "tool_face_normal": nA.tolist()}
    return KeyPosePlan(
        "pound",
        [
            KeyPose("pre-pound", pre, {**c, "gap": s.pound_offset}),
            KeyPose("post-pound", post, {**c, "gap": -s.pound_depth}),
        ],
        variant,
    )


@skill("pound")
def plan(inp: SkillInput) -> KeyPosePlan:
    return pound(inp.tool_fn, inp.target_fn, inp.settings, inp.variant, inp.grasp)
