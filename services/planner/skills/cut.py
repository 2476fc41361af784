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
    about,
    align_with_opposite,
    motion,
    sign,
)

PITCH_BLOCK = 24  # key-pose variants per blade pitch: the planner's first 24 level, the next 24 pitched


def blade_axes(tool_fn: RegionGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(long, middle, thin) orthonormal world axes (3,) of a blade region: ``thin`` is the OBB's shortest
    edge; in the blade's plane (⟂ ``thin``) ``long`` is the principal axis of the points (PCA), ``middle``
    completes the frame. The minimum-volume box of a rounded blade (a spatula's round tip, a noisy
    reconstruction) turns freely in that plane — measured 13–34° off the blade's principal axis on the
    pipeline's spatula regions, against 0–7° for PCA — and a turned long axis enters the target tip first."""
    thin = tool_fn.obb.rotation[:, 2]
    p = tool_fn.points - tool_fn.points.mean(axis=0)
    p = p - np.outer(p @ thin, thin)
    long = np.linalg.svd(p, full_matrices=False)[2][0] if len(p) >= 3 else tool_fn.obb.rotation[:, 0]
    long = long - (long @ thin) * thin
    n = np.linalg.norm(long)
    long = long / n if n > 1e-9 else tool_fn.obb.rotation[:, 0]
    return long, np.cross(thin, long), thin


def cutting_vector(tool_fn: RegionGeometry, variant: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction): from the OBB centre, perpendicular to the shortest edge — along the middle
    axis (the blade's width; ``blade_axes``). Sign: towards world −z for variant 0 (ties → +x), flipped by
    variant bit 2."""
    d = blade_axes(tool_fn)[1].copy()
    key = -d[2] if abs(d[2]) > 1e-6 else d[0]
    if key < 0:
        d = -d
    return tool_fn.obb.center, d * sign(variant, 2)


def handle_clearance_shift(
    held: np.ndarray,
    target: np.ndarray,
    normal: np.ndarray,
    u: np.ndarray,
    top: float,
    margin: float = 0.01,
    band: float = 0.01,
) -> float:
    """Extra slide (m, >= 0) along the horizontal unit ``u`` (blade → handle) that takes every grasp-region
    point lower than ``margin`` above the target's ``top`` (along the target normal ``normal``) at least
    ``margin`` beyond the target's far extent along ``u`` within ``band`` of it across — the handle passes
    beside the target, not through it. ``held`` (N, 3): the grasp region at the post-cut pose; ``target``
    (M, 3): the target region; world frame, metres."""
    low = held[held @ normal < top + margin]
    if len(low) == 0 or len(target) == 0:
        return 0.0
    from scipy.ndimage import maximum_filter1d

    w = np.cross(normal, u)
    ct, at = target @ w, target @ u
    k0 = np.floor(ct.min() / band)
    kt = (np.floor(ct / band) - k0).astype(int)
    amax = np.full(kt.max() + 1, -np.inf)  # the target's far extent along u per band across
    np.maximum.at(amax, kt, at)
    amax = maximum_filter1d(amax, size=3, mode="constant", cval=-np.inf)  # a band and its neighbours
    kg = (np.floor(low @ w / band) - k0).astype(int)
    ok = (kg >= 0) & (kg < len(amax))
    if not ok.any():
        return 0.0
    need = amax[kg[ok]] + margin - low[ok] @ u
    need = need[np.isfinite(need)]
    return float(max(0.0, need.max())) if len(need) else 0.0


def span_depth(
    blade: np.ndarray, target: np.ndarray, normal: np.ndarray, fraction: float, depth: float, cap: float
) -> float:
    """The post-cut depth (m) below the target's top at which the blade's points under the top span
    ``fraction`` of the shorter of the target's and the blade's extent along the blade's long axis in the
    plane ⟂ ``normal`` — never less than ``depth``, never more than ``cap`` (when ``cap`` < ``depth``:
    ``depth``). A level blade spans its whole length at any depth (``depth`` is returned); a pitched one
    enters tip first and spans depth / tan(pitch). ``blade`` (N, 3): the function part at the cutting
    orientation (any offset); ``target`` (M, 3): the target region; world frame, metres."""
    h = blade @ normal
    flat = blade - np.outer(h, normal)
    c = flat - flat.mean(axis=0)
    long = np.linalg.svd(c, full_matrices=False)[2][0] if len(c) >= 3 else np.zeros(3)
    if np.linalg.norm(long) < 1e-9:
        return depth
    a = blade @ long
    want = fraction * min(float(np.ptp(a)), float(np.ptp(target @ long)))
    rise = h - h.min()  # each point's height above the blade's lowest point
    order = np.argsort(rise, kind="stable")
    lo, hi = np.minimum.accumulate(a[order]), np.maximum.accumulate(a[order])
    reached = hi - lo >= want
    k = int(np.argmax(reached)) if reached.any() else len(order) - 1
    return max(depth, min(float(rise[order][k]), cap))


def cut(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
    grasp: RegionGeometry | None = None,
) -> KeyPosePlan:
    """Pre-cut: cutting vector opposite the target normal (variants 8, 16, … take a whole target's sides;
    each block of ``PITCH_BLOCK`` variants takes the next of ``cut_pitches_deg``, turning the blade in its
    own vertical plane, handle side up — level first), ``cut_offset`` above it; post: ``cut_depth`` in —
    at most 70 % of the function region's extent along the cutting vector, so the blade, not the hand
    behind it, enters the target. With ``grasp``, the blade slides along itself until the hand is 4 cm and
    the handle ``handle_clearance_shift`` beyond the target's far side, never so far that less than
    ``cut_span_fraction`` of the shorter of the target's and the blade's extent along it stays covered."""
    o, v = cutting_vector(tool_fn, variant)
    normals = target_fn.approach_normals()  # from above first; a whole object also from its sides
    nB = normals[(variant // 8) % len(normals)]
    R = align_with_opposite(v, nB, variant)
    long = blade_axes(tool_fn)[0]
    pitch = np.radians(s.cut_pitches_deg[(variant // PITCH_BLOCK) % len(s.cut_pitches_deg)])
    if pitch and grasp is not None:  # raise the handle's side: turn about the level axis across the blade
        axis = np.cross(nB, R @ long)
        if np.linalg.norm(axis) > 1e-6:
            turns = [about(axis, a) @ R for a in (pitch, -pitch)]
            R = max(turns, key=lambda Rp: float((Rp @ (grasp.centroid - o)) @ nB))
    top = float((target_fn.points @ nB).max())
    blade = (tool_fn.points - o) @ R.T  # the function part at the cutting orientation, about o
    low = float((blade @ nB).min())
    base = target_fn.centroid - (target_fn.centroid @ nB) * nB
    depth = min(s.cut_depth, 0.7 * float(np.ptp((tool_fn.points - o) @ v)))
    if pitch and nB[2] > 0.7:  # tip first from above: deeper, until the blade inside spans most of it
        height = top - s.table_z * float(nB[2])  # the target's top above the table, along its normal
        rest = 0.7 * float(np.ptp(blade @ nB))  # the blade, not what holds it
        depth = span_depth(blade, target_fn.points, nB, s.cut_span_fraction, depth, min(height - 0.01, rest))
    if grasp is not None:  # slide along the blade so the grasp (the hand) is beyond the target's rim
        g = R @ (grasp.centroid - o)
        g_h = g - (g @ nB) * nB
        if np.linalg.norm(g_h) > 1e-6:
            u = g_h / np.linalg.norm(g_h)
            # The target's extent along u, from its centroid; the blade, centred at the shift, covers
            # [shift - half, shift + half] of it and must keep ``cut_span_fraction`` of the shorter of
            # the two inside (the handle's side of the target is what the slide gives up).
            along = (target_fn.points - target_fn.centroid) @ u
            far, near = float(along.max()), float(along.min())
            half = float(np.ptp((tool_fn.points - o) @ long)) / 2
            need = s.cut_span_fraction * min(far - near, 2 * half)
            cap = max(0.0, far + half - need)
            shift = min(max(0.0, far + 0.04 - float(np.linalg.norm(g_h))), cap)
            post0 = motion(R, o, base + shift * u + (top - depth - low) * nB)
            held = grasp.points @ post0[:3, :3].T + post0[:3, 3]
            shift = min(shift + handle_clearance_shift(held, target_fn.points, nB, u, top), cap)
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
