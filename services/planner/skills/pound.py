"""Pound (paper appendix): strike the target's function part with the tool's striking face."""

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
    pick,
)


def striking_low(tool: np.ndarray, target: np.ndarray, normal: np.ndarray, margin: float = 0.005) -> float:
    """The tool surface's lowest point along ``normal`` (m) among the points that land over the target:
    ``tool`` (N, 3) about its centroid at the striking orientation, ``target`` (M, 3) about its centroid,
    both placed on one line along ``normal``; a tool point is over the target when its position across
    ``normal`` is within ``margin`` of a target point's. All the tool's points when none is (a tool narrower
    than the gap between target points). A striking face off level (a reconstructed head turned 30° in its
    box) would otherwise meet the target with its far end beside it, the part over the head still above it.
    """
    from scipy.spatial import cKDTree

    h = tool @ normal
    across_tool = tool - np.outer(h, normal)
    across_target = target - np.outer(target @ normal, normal)
    d, _ = cKDTree(across_target).query(across_tool, distance_upper_bound=margin)
    over = np.isfinite(d)
    return float(h[over].min() if over.any() else h.min())


def pound(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
    grasp: RegionGeometry | None = None,
) -> KeyPosePlan:
    """Pre-pound: tool function normal opposite the target's, regions ``pound_offset`` apart; post: in contact
    (the paper) and ``pound_depth`` further, as a strike follows through (0: exactly touching) — measured
    from the tool's lowest point over the target (``striking_low``).
    The tool's striking face is a candidate from :meth:`RegionGeometry.face_normals` (variant-enumerated)."""
    lever = None if grasp is None else tool_fn.centroid - grasp.centroid
    nB = target_fn.normal()
    nA, rest = pick(tool_fn.face_normals(lever, toward=-nB), variant)
    R = align_with_opposite(nA, nB, rest)
    cA = tool_fn.centroid
    top = float((target_fn.points @ nB).max())  # the target surface, along its normal
    rotated = (tool_fn.points - cA) @ R.T
    base = target_fn.centroid - (target_fn.centroid @ nB) * nB  # in-plane position: over the target centroid
    low = striking_low(rotated, target_fn.points - target_fn.centroid, nB)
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
