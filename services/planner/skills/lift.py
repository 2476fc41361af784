"""Lift (paper appendix): insert the tool's tip into the target's socket (a handle, a ring), then lift."""

from __future__ import annotations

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
    pick,
    rotation_between,
    shift,
    sign,
    spin,
)


def insertion_vector(
    tool_fn: RegionGeometry, grasp: RegionGeometry, variant: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction) along the longest OBB edge, from the endpoint farther from the grasp region
    (the tip), pointing outwards; variant bit 2 takes the other end."""
    obb = tool_fn.obb
    a = obb.rotation[:, 0]
    if (obb.center - grasp.centroid) @ a < 0:
        a = -a
    a = a * sign(variant, 2)
    return obb.center + a * obb.extents[0] / 2, a


def socket_vector(target_fn: RegionGeometry, variant: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction) along the shortest OBB edge from the OBB centre, pointing away from the robot
    base at the world origin (so the tool is pushed away from the arm), or downwards when the axis is
    mostly vertical; variant bit 3 flips it."""
    obb = target_fn.obb
    s = obb.rotation[:, 2]
    if abs(s[2]) > 0.7:  # a vertical socket (a ring lying flat) is entered from above
        if s[2] > 0:
            s = -s
    else:
        horizontal = obb.center * [1.0, 1.0, 0.0]
        if s @ horizontal < 0:
            s = -s
    return obb.center, s * sign(variant, 3)


def lift(
    tool_fn: RegionGeometry,
    grasp: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
) -> KeyPosePlan:
    """Pre-insert: insertion vector along the socket vector, tip ``insert_offset`` before the socket centre;
    post-insert: ``insert_distance`` along it (from above: no deeper than ``table_clearance`` over the
    table); post-lift: ``lift_height`` up. A socket region in separate pieces (a pot's two handles) is
    entered at one piece, the one nearest to the robot first; the variant enumerates them."""
    target_fn, variant = pick(target_fn.pieces(), variant)
    tip, u = insertion_vector(tool_fn, grasp, variant)
    c, sv = socket_vector(target_fn, variant)
    R = about(sv, spin(variant)) @ rotation_between(u, sv)
    pre = motion(R, tip, c - s.insert_offset * sv)
    dist = s.insert_distance
    if sv[2] < -0.5:  # entering from above: the tip stops ``table_clearance`` above the table
        tip_z = float((c - s.insert_offset * sv)[2])
        dist = min(dist, max(0.0, (tip_z - s.table_z - s.table_clearance) / -sv[2]))
    post = shift(pre, dist * sv)
    up = shift(post, s.lift_height * UP)
    con = {"insertion_vector": (R @ u).tolist(), "socket_vector": sv.tolist()}
    return KeyPosePlan(
        "lift",
        [
            KeyPose("pre-insert", pre, {**con, "offset": s.insert_offset}),
            KeyPose("post-insert", post, {**con, "moved": dist}),
            KeyPose("post-lift", up, {**con, "lifted": s.lift_height}),
        ],
        variant,
        {
            "insertion_vector": {"origin": tip.tolist(), "direction": u.tolist()},
            "socket_vector": {"origin": c.tolist(), "direction": sv.tolist()},
        },
    )


@skill("lift")
def plan(inp: SkillInput) -> KeyPosePlan:
    return lift(inp.tool_fn, inp.grasp, inp.target_fn, inp.settings, inp.variant)
