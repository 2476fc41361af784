"""Lift (paper appendix): insert the tool's tip into the target's socket (a handle, a ring), then lift."""

from __future__ import annotations

import numpy as np
import trimesh

from services.common.geometry import sample_surface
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


# A socket region lower than this fraction of its horizontal spread lies flat (a ring on the table:
# entered from above). Measured on the scene kit's ground truth: rings 0.11-0.18, handles 0.44 and more.
FLAT_RATIO = 0.3
# A handle this far (m, horizontally) from the body's centre is on its side (a mug's, a pot's: 4.3-11 cm);
# nearer, it arches over the top (a bucket's bail, a kettle's handle: under 1 cm, 1.6 cm on a reconstruction).
SIDE_OFFSET = 0.03


def socket_axis(points: np.ndarray, body_centre: np.ndarray) -> tuple[np.ndarray, str]:
    """(unit axis (world frame) through a socket's opening, its kind: ``flat``, ``side`` or ``top``) from
    the socket region's points (N, 3) and the centre of the whole target (3,): vertical for a region lying
    flat; else horizontal, across the direction from the body's centre to a handle on its side, or across
    the long horizontal spread of one arching over the top. A handle's loop lies in a vertical plane
    through the body's axis, and these cues hold when the region also takes in some of the body beside the
    handle, which tilts its smallest box edge by tens of degrees (measured on the embedded pipeline: 7-48°,
    against 0.2-6° for this)."""
    p = np.asarray(points, dtype=np.float64)
    c = p.mean(axis=0)
    xy = p[:, :2] - c[:2]
    _, evec = np.linalg.eigh(np.cov(xy.T))  # ascending: evec[:, 1] the long horizontal spread
    if np.ptp(p[:, 2]) < FLAT_RATIO * np.ptp(xy @ evec[:, 1]):
        return np.array([0.0, 0.0, 1.0]), "flat"
    off = (c - np.asarray(body_centre, dtype=np.float64))[:2]
    side = bool(np.linalg.norm(off) > SIDE_OFFSET)
    d = np.array([-off[1], off[0]]) if side else evec[:, 0]
    return np.array([d[0], d[1], 0.0]) / np.linalg.norm(d), "side" if side else "top"


# Target-mesh points further than this (m) from every socket point belong to the body, not to the handle.
BODY_GAP = 0.015
# The thickest handle taken from a region's smallest box edge (m); a region that took in more is capped.
MAX_HANDLE_THICKNESS = 0.025
# A tool goes in this far (m) under a handle over the top, or midway up the opening where that is lower:
# the lift catches the handle at once, and a knob on a lid under it is passed over.
UNDER_HANDLE = 0.012


def opening_height(
    points: np.ndarray, target_mesh: trimesh.Trimesh, thickness: float = 0.0, n: int = 6000
) -> float | None:
    """World z where a tool goes in under a handle arching over the top: ``UNDER_HANDLE`` below its
    underside (the 98th percentile of the socket region's ``points`` (N, 3), less the handle's
    ``thickness``, m), or midway between that and the body's top under it (98th percentile of ``n``
    area-uniform samples of the target mesh further than ``BODY_GAP`` from the region and within
    ``BODY_GAP`` of its horizontal bounds) where that is higher. None when no body lies under it or the
    opening is under 1 cm. The region's own points cannot give it: on a reconstruction they
    reach down into what fills the space under the handle (a basket's went down to the table; its box
    centre was 4 cm low, inside the rim)."""
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64)
    V, _ = sample_surface(np.asarray(target_mesh.vertices), np.asarray(target_mesh.faces), n, seed=0)
    d, _ = cKDTree(p).query(V, distance_upper_bound=BODY_GAP)
    lo, hi = p[:, :2].min(axis=0) - BODY_GAP, p[:, :2].max(axis=0) + BODY_GAP
    body = V[~np.isfinite(d) & np.all((V[:, :2] >= lo) & (V[:, :2] <= hi), axis=1)]
    if len(body) < 10:
        return None
    under = float(np.percentile(p[:, 2], 98)) - thickness
    top = float(np.percentile(body[:, 2], 98))
    return max((under + top) / 2, under - UNDER_HANDLE) if under - top > 0.01 else None


# The region box's smallest edge is exact on a clean region (within 1.7° of socket_axis on the scene kit's
# ground truth); further than this from socket_axis, the region has taken in some of the body.
BOX_AGREES_DEG = 10.0


def socket_vector(
    target_fn: RegionGeometry, variant: int = 0, target_mesh: trimesh.Trimesh | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction): the socket region's OBB centre and shortest edge, unless ``target_mesh``
    (the whole target, world frame) is given and :func:`socket_axis` lies more than ``BOX_AGREES_DEG``
    from that edge: a region that took in some of the body. Then along :func:`socket_axis`, and for a
    handle arching over the top at the height of the region's centroid (the box reaches down to the rim or
    lid taken in with it: measured 7-23 mm low on the embedded pipeline). Pointing away from the robot
    base at the world origin (so the tool is pushed away from the arm), or downwards when the axis is
    mostly vertical; variant bit 3 flips it. With ``target_mesh``, a handle on the side or over the top is
    entered level (its loop stands upright), and one over the top at the height :func:`opening_height` gives
    where the body lies under it (the handle's thickness: the box's smallest edge, at most ``MAX_HANDLE_THICKNESS``)."""
    obb = target_fn.obb
    c, s = np.array(obb.center, dtype=np.float64), obb.rotation[:, 2]
    if target_mesh is not None and len(target_mesh.faces) and len(target_fn.points) >= 3:
        axis, kind = socket_axis(target_fn.points, target_mesh.centroid)
        if abs(float(axis @ s)) < np.cos(np.radians(BOX_AGREES_DEG)):
            s = axis
            if kind == "top":
                c[2] = float(target_fn.centroid[2])
        if kind != "flat" and np.linalg.norm(s[:2]) > 0.5:
            s = np.array([s[0], s[1], 0.0]) / np.linalg.norm(s[:2])
        if kind == "top":
            t = min(float(obb.extents.min()), MAX_HANDLE_THICKNESS)
            z = target_fn.memo(
                ("opening", id(target_mesh), t), lambda: opening_height(target_fn.points, target_mesh, t)
            )
            if z is not None:
                c[2] = z
    if abs(s[2]) > 0.7:  # a vertical socket (a ring lying flat) is entered from above
        if s[2] > 0:
            s = -s
    else:
        horizontal = c * [1.0, 1.0, 0.0]
        if s @ horizontal < 0:
            s = -s
    return c, s * sign(variant, 3)


# A function region this share of whose points lie within SHARED_GAP (m) of the grasp region is the grasp
# region (a tool held by the part it acts with).
SHARED_SHARE, SHARED_GAP = 0.8, 0.005


def held_by_function(tool_fn: RegionGeometry, grasp: RegionGeometry) -> bool:
    """Whether the tool is held by the part that goes into the socket: at least ``SHARED_SHARE`` of the
    function region's points within ``SHARED_GAP`` of the grasp region's (once per region pair: the key
    poses of every variant and the grasp ranking ask)."""
    from scipy.spatial import cKDTree

    if tool_fn is grasp:
        return True

    def share() -> bool:
        d, _ = cKDTree(grasp.points).query(tool_fn.points, distance_upper_bound=SHARED_GAP)
        return bool(np.mean(np.isfinite(d)) >= SHARED_SHARE)

    return tool_fn.memo(("held_by", id(grasp)), share)


def near_inserted_end(point: np.ndarray, tool_fn: RegionGeometry, reach: float) -> bool:
    """Whether a grasp at ``point`` (3,), world frame (its contact centre), on a tool held by the part that
    goes in lies under ``reach`` (m) from both ends of that part (its longest box edge): whichever end goes
    in, the hand is under ``reach`` behind it. A pen's barrel (13 cm) has such grasps in its middle, a
    chopstick (23 cm) none."""
    obb = tool_fn.obb
    along = abs(float((np.asarray(point, dtype=np.float64) - obb.center) @ obb.rotation[:, 0]))
    return float(obb.extents[0]) / 2 + along < reach


def lift(
    tool_fn: RegionGeometry,
    grasp: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
    target_mesh: trimesh.Trimesh | None = None,
) -> KeyPosePlan:
    """Pre-insert: insertion vector along the socket vector, tip ``insert_offset`` before the socket centre;
    post-insert: ``insert_distance`` along it (from above: no deeper than ``table_clearance`` over the
    table), the hand ``lift_hand_clearance`` from the target there when the tool is held by the part that
    goes in (:func:`held_by_function`); post-lift: ``lift_height`` up. A socket region in separate pieces
    (a pot's two handles) is entered at one piece, the one nearest to the robot first; the variant
    enumerates them. ``target_mesh``: the whole target (world frame), for :func:`socket_vector`."""
    target_fn, variant = pick(target_fn.pieces(), variant)
    tip, u = insertion_vector(tool_fn, grasp, variant)
    c, sv = socket_vector(target_fn, variant, target_mesh)
    R = about(sv, spin(variant)) @ rotation_between(u, sv)
    pre = motion(R, tip, c - s.insert_offset * sv)
    dist = s.insert_distance
    if sv[2] < -0.5:  # entering from above: the tip stops ``table_clearance`` above the table
        tip_z = float((c - s.insert_offset * sv)[2])
        dist = min(dist, max(0.0, (tip_z - s.table_z - s.table_clearance) / -sv[2]))
    post = shift(pre, dist * sv)
    up = shift(post, s.lift_height * UP)
    con = {"insertion_vector": (R @ u).tolist(), "socket_vector": sv.tolist()}
    # Held by the part that goes in (a pen's barrel, a stick), the fingers may end up at the socket.
    held = held_by_function(tool_fn, grasp)
    keep = {"hand_clearance": s.lift_hand_clearance} if held else {}
    return KeyPosePlan(
        "lift",
        [
            KeyPose("pre-insert", pre, {**con, "offset": s.insert_offset}),
            KeyPose("post-insert", post, {**con, "moved": dist, **keep}),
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
    return lift(inp.tool_fn, inp.grasp, inp.target_fn, inp.settings, inp.variant, inp.target_mesh)
