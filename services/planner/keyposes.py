"""Object-level key poses for pound, cut, lift, sweep and pour (paper appendix, "Low-Level Skill
Implementation"), computed from the three affordance regions in the world frame (z up, metres).

A key pose is a rigid motion ``M`` (4×4) of the tool from where it lies now: the tool at the key pose
is ``M · (tool now)``, so ``T_world_ee(key) = M · T_world_ee(grasp)`` for a grasp planned on the tool
as it lies (equivalently ``T_world_tool(key) · T_tool_ee(grasp)`` with the tool frame = its current
placement).

Normals: region normals are the reconstructed mesh's outward face normals. A region's normal is their
area-weighted mean (unit); for a thin or closed region where that mean nearly cancels, the OBB axis
closest to it is used, signed like the mean (or away from the object's centre).

Ambiguities — which of two OBB directions, the free rotation about an aligned axis, which sample on a
region — are resolved deterministically for ``variant = 0`` and enumerated by ``variant = 1, 2, …``,
which the planner uses when it resamples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from services.common.errors import InvalidInputError
from services.common.geometry import OBB, sample_surface
from services.planner.config import KeyPoseSettings

UP = np.array([0.0, 0.0, 1.0])


@dataclass
class RegionGeometry:
    """World-frame geometry of one region: points (N, 3), outward unit normals (N, 3), its OBB."""

    points: np.ndarray
    normals: np.ndarray
    obb: OBB

    @classmethod
    def from_region(cls, region) -> RegionGeometry:
        if region.points_world is None:
            raise InvalidInputError(
                "region", "needs world-frame points (call Region.with_world(T_world_camera))"
            )
        return cls(np.asarray(region.points_world), np.asarray(region.normals_world), region.obb_world)

    @classmethod
    def from_points(cls, points: np.ndarray, normals: np.ndarray) -> RegionGeometry:
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0 or not np.isfinite(p).all():
            raise InvalidInputError("region.points", f"expected finite non-empty (N, 3), got {p.shape}")
        n = np.asarray(normals, dtype=np.float64)
        if n.shape != p.shape:
            raise InvalidInputError("region.normals", f"expected {p.shape}, got {n.shape}")
        return cls(p, n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12), OBB.from_points(p))

    @classmethod
    def from_faces(
        cls, vertices: np.ndarray, faces: np.ndarray, n: int = 3000, seed: int = 0
    ) -> RegionGeometry:
        """A region sampled area-uniformly on mesh ``faces`` (world frame), with their face normals — e.g. the
        ground-truth faces of a scene-kit part."""
        v = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces)
        if len(faces) == 0:
            raise InvalidInputError("region.faces", "no faces")
        pts, fi = sample_surface(v, faces, n, seed=seed)
        tri = v[faces[fi]]
        return cls.from_points(pts, np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)

    def normal(self) -> np.ndarray:
        """The region's outward unit normal (see module docstring)."""
        m = self.normals.mean(axis=0)
        if np.linalg.norm(m) >= 0.5:
            return m / np.linalg.norm(m)
        axes = self.obb.rotation.T
        k = int(np.argmax(np.abs(axes @ m))) if np.linalg.norm(m) > 1e-6 else 2
        a = axes[k]
        return a if a @ m >= 0 else -a

    def face_normals(
        self, lever: np.ndarray | None = None, toward: np.ndarray | None = None, min_support: float = 0.02
    ) -> list[np.ndarray]:
        """Candidate contact-face normals, best first: the six signed OBB axes ranked by the share of region
        normals within 30° of them (the face must exist), times — given a ``lever`` direction (grasp →
        function) — how perpendicular they are to it (a striking or pushing face faces across the lever),
        times — given the direction the face must end up facing (``toward``) — how little the tool has to
        turn (a hammer lying flat strikes with a side face, not by being turned upside down, which would put
        the hand under it). The mean normal leads when it is well defined (a single face)."""
        axes = np.concatenate([self.obb.rotation.T, -self.obb.rotation.T])
        support = (self.normals @ axes.T > np.cos(np.radians(30))).mean(axis=0)
        perp = (
            np.ones(6) if lever is None else 1.0 - np.abs(axes @ (lever / max(np.linalg.norm(lever), 1e-12)))
        )
        turn = np.ones(6) if toward is None else 0.1 + (1.0 + axes @ (toward / np.linalg.norm(toward))) / 2
        order = np.argsort(-(support * (0.25 + perp) * turn), kind="stable")
        out = [axes[i] for i in order if support[i] >= min_support]
        m = self.normals.mean(axis=0)
        if np.linalg.norm(m) >= 0.5 and (toward is None or m @ toward > -0.5):
            out.insert(0, m / np.linalg.norm(m))
        return out or [self.normal()]

    def transformed(self, M: np.ndarray) -> RegionGeometry:
        return RegionGeometry(
            self.points @ M[:3, :3].T + M[:3, 3], self.normals @ M[:3, :3].T, self.obb.transformed(M)
        )


@dataclass
class KeyPose:
    """One named key pose: ``M`` (4, 4) moves the tool from its current placement; ``constraint`` holds the
    numbers the pose was built to satisfy (for checks and for the client)."""

    name: str
    M: np.ndarray
    constraint: dict = field(default_factory=dict)


@dataclass
class KeyPosePlan:
    task: str
    poses: list[KeyPose]
    variant: int
    vectors: dict = field(
        default_factory=dict
    )  # cutting / insertion / socket / pour vectors used, world frame


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) minimal rotation taking unit vector ``a`` onto unit vector ``b`` (any axis ⟂ a if opposite)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-9:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp)).as_matrix()
    return Rotation.from_rotvec(v / np.linalg.norm(v) * np.arctan2(np.linalg.norm(v), c)).as_matrix()


def _about(axis: np.ndarray, angle: float) -> np.ndarray:
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()


def _motion(R: np.ndarray, pivot: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(4, 4) motion rotating by R about ``pivot`` and moving the pivot to ``target``."""
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = target - R @ pivot
    return M


def _shift(M: np.ndarray, d: np.ndarray) -> np.ndarray:
    out = M.copy()
    out[:3, 3] += d
    return out


def _spin(variant: int) -> float:
    """Free rotation about an aligned axis: 0, 90°, 180°, 270°, then 45° steps."""
    return float(np.radians([0, 90, 180, 270, 45, 135, 225, 315][variant % 8]))


def _sign(variant: int, bit: int) -> float:
    return -1.0 if (variant >> bit) & 1 else 1.0


def _align_with_opposite(tool_dir: np.ndarray, target_normal: np.ndarray, variant: int) -> np.ndarray:
    """R with R·tool_dir = −target_normal, then spun about target_normal by the variant's angle."""
    R = rotation_between(tool_dir, -target_normal)
    return _about(target_normal, _spin(variant)) @ R


def _pick(cands: list[np.ndarray], variant: int) -> tuple[np.ndarray, int]:
    """Candidate ``variant % n`` and the remaining variant index for the other ambiguities."""
    return cands[variant % len(cands)], variant // len(cands)


def pound(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
    grasp: RegionGeometry | None = None,
) -> KeyPosePlan:
    """Pre-pound: tool function normal opposite the target's, regions ``pound_offset`` apart; post: touching.
    The tool's striking face is a candidate from :meth:`RegionGeometry.face_normals` (variant-enumerated)."""
    lever = None if grasp is None else tool_fn.centroid - grasp.centroid
    nB = target_fn.normal()
    nA, rest = _pick(tool_fn.face_normals(lever, toward=-nB), variant)
    R = _align_with_opposite(nA, nB, rest)
    cA = tool_fn.centroid
    top = float((target_fn.points @ nB).max())  # the target surface, along its normal
    rotated = (tool_fn.points - cA) @ R.T
    low = float((rotated @ nB).min())  # tool surface lowest point along nB, relative to its centroid
    base = target_fn.centroid - (target_fn.centroid @ nB) * nB  # in-plane position: over the target centroid
    pre = _motion(R, cA, base + (top + s.pound_offset - low) * nB)
    post = _motion(R, cA, base + (top - low) * nB)
    c = {"tool_normal": (R @ nA).tolist(), "target_normal": nB.tolist(), "tool_face_normal": nA.tolist()}
    return KeyPosePlan(
        "pound",
        [
            KeyPose("pre-pound", pre, {**c, "gap": s.pound_offset}),
            KeyPose("post-pound", post, {**c, "gap": 0.0}),
        ],
        variant,
    )


def cutting_vector(tool_fn: RegionGeometry, variant: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction): from the OBB centre, perpendicular to the shortest edge — along the middle
    axis (the blade's width). Sign: towards world −z for variant 0 (ties → +x), flipped by variant bit 2."""
    obb = tool_fn.obb
    d = obb.rotation[:, 1].copy()
    key = -d[2] if abs(d[2]) > 1e-6 else d[0]
    if key < 0:
        d = -d
    return obb.center, d * _sign(variant, 2)


def cut(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
    grasp: RegionGeometry | None = None,
) -> KeyPosePlan:
    """Pre-cut: cutting vector opposite the target normal, ``cut_offset`` above it; post: ``cut_depth`` in —
    at most 70 % of the function region's extent along the cutting vector, so the blade, not the hand
    behind it, enters the target."""
    o, v = cutting_vector(tool_fn, variant)
    nB = target_fn.normal()
    R = _align_with_opposite(v, nB, variant)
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
    pre = _motion(R, o, base + (top + s.cut_offset - low) * nB)
    post = _motion(R, o, base + (top - depth - low) * nB)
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


def insertion_vector(
    tool_fn: RegionGeometry, grasp: RegionGeometry, variant: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction) along the longest OBB edge, from the endpoint farther from the grasp region
    (the tip), pointing outwards; variant bit 2 takes the other end."""
    obb = tool_fn.obb
    a = obb.rotation[:, 0]
    if (obb.center - grasp.centroid) @ a < 0:
        a = -a
    a = a * _sign(variant, 2)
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
    return obb.center, s * _sign(variant, 3)


def lift(
    tool_fn: RegionGeometry,
    grasp: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
) -> KeyPosePlan:
    """Pre-insert: insertion vector along the socket vector, tip ``insert_offset`` before the socket centre;
    post-insert: ``insert_distance`` along it; post-lift: ``lift_height`` up."""
    tip, u = insertion_vector(tool_fn, grasp, variant)
    c, sv = socket_vector(target_fn, variant)
    R = _about(sv, _spin(variant)) @ rotation_between(u, sv)
    pre = _motion(R, tip, c - s.insert_offset * sv)
    post = _shift(pre, s.insert_distance * sv)
    up = _shift(post, s.lift_height * UP)
    con = {"insertion_vector": (R @ u).tolist(), "socket_vector": sv.tolist()}
    return KeyPosePlan(
        "lift",
        [
            KeyPose("pre-insert", pre, {**con, "offset": s.insert_offset}),
            KeyPose("post-insert", post, {**con, "moved": s.insert_distance}),
            KeyPose("post-lift", up, {**con, "lifted": s.lift_height}),
        ],
        variant,
        {
            "insertion_vector": {"origin": tip.tolist(), "direction": u.tolist()},
            "socket_vector": {"origin": c.tolist(), "direction": sv.tolist()},
        },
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
    by ``table_clearance``."""
    d = np.asarray(direction, dtype=np.float64) * [1.0, 1.0, 0.0]
    if np.linalg.norm(d) < 1e-9:
        raise InvalidInputError("sweep_direction", "must have a horizontal component")
    d /= np.linalg.norm(d)
    lever = None if grasp is None else tool_fn.centroid - grasp.centroid
    nA, rest = _pick(tool_fn.face_normals(lever, toward=d), variant)
    p, ns = sweep_normal(target_fn, d, rest)
    R = _align_with_opposite(nA, ns, rest)
    cA = tool_fn.centroid
    reach = float((((tool_fn.points - cA) @ R.T) @ ns).min())  # tool surface closest to the target, along ns
    pre = _motion(R, cA, p + (s.sweep_offset - reach) * ns)
    if tool_points is not None:  # the whole tool slides over the table, never into it
        low = float((tool_points @ pre[:3, :3].T + pre[:3, 3])[:, 2].min())
        if low < s.table_clearance:
            pre = _shift(pre, (s.table_clearance - low) * UP)
    post = _shift(pre, s.sweep_distance * d)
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
        {"target_point": p.tolist()},
    )


def pour_region(tool_fn: RegionGeometry, grasp: RegionGeometry, fraction: float) -> RegionGeometry:
    """The spout / end-cap: the ``fraction`` of function-region points farthest from the grasp region,
    along the grasp → function direction."""
    axis = tool_fn.centroid - grasp.centroid
    if np.linalg.norm(axis) < 1e-9:
        axis = tool_fn.obb.rotation[:, 0]
    axis = axis / np.linalg.norm(axis)
    proj = tool_fn.points @ axis
    keep = proj >= np.quantile(proj, 1.0 - fraction)
    return RegionGeometry.from_points(tool_fn.points[keep], tool_fn.normals[keep])


def pour(
    tool_fn: RegionGeometry,
    grasp: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    variant: int = 0,
) -> KeyPosePlan:
    """Receiving rim circle on the target; pour point on the spout, biased away from the grasp. Pre-pour: pour
    point ``pour_height`` above the rim at ``pour_lateral`` × radius from its centre (on the side towards the
    tool), pour direction tilted ``pre_pour_tilt_deg`` below horizontal towards the rim centre; post-pour:
    same point, tilted ``post_pour_tilt_deg``."""
    rim_top = float(target_fn.points[:, 2].max())
    lo, hi = target_fn.points[:, :2].min(0), target_fn.points[:, :2].max(0)
    centre = np.array([*(lo + hi) / 2, rim_top])
    radius = float((hi - lo).max()) / 2
    spout = pour_region(tool_fn, grasp, s.pour_tip_fraction)
    out_dir = spout.obb.rotation[:, 2]
    if (spout.obb.center - grasp.centroid) @ out_dir < 0:  # outward = away from the grasp side
        out_dir = -out_dir
    far = np.argsort(-np.linalg.norm(spout.points - grasp.centroid, axis=1), kind="stable")
    pour_pt = spout.points[far[min(variant, len(far) - 1)]]
    # Approach side: from the tool's current side of the target, horizontally.
    side = (tool_fn.centroid - centre) * [1.0, 1.0, 0.0]
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([-1.0, 0.0, 0.0])
    side = _about(UP, _spin(variant)) @ side
    place = centre + s.pour_lateral * radius * side + s.pour_height * UP
    toward = -side  # horizontal, towards the rim centre

    def oriented(tilt_deg: float) -> np.ndarray:
        horiz = out_dir * [1.0, 1.0, 0.0]
        yaw = (
            rotation_between(horiz / np.linalg.norm(horiz), toward)
            if np.linalg.norm(horiz) > 1e-6
            else np.eye(3)
        )
        d0 = yaw @ out_dir
        elev = np.arcsin(np.clip(d0[2], -1, 1))
        axis = np.cross(UP, toward)
        return _about(axis, elev + np.radians(tilt_deg)) @ yaw  # positive rotation about UP×toward tips down

    R_pre, R_post = oriented(s.pre_pour_tilt_deg), oriented(s.post_pour_tilt_deg)
    pre = _motion(R_pre, pour_pt, place)
    post = _motion(R_post, pour_pt, place)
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
                    "height": s.pour_height,
                },
            ),
            KeyPose(
                "post-pour",
                post,
                {
                    "tilt_deg": s.post_pour_tilt_deg,
                    "pour_direction": (R_post @ out_dir).tolist(),
                    "height": s.pour_height,
                },
            ),
        ],
        variant,
        {"rim": rim, "pour_point": pour_pt.tolist(), "pour_direction": out_dir.tolist()},
    )


def key_poses(
    task: str,
    tool_grasp: RegionGeometry,
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    settings: KeyPoseSettings | None = None,
    variant: int = 0,
    sweep_direction: np.ndarray | None = None,
    tool_points: np.ndarray | None = None,
) -> KeyPosePlan:
    """Key poses for ``task`` in {pound, cut, lift, sweep, pour}; ``tool_points`` (N, 3) world points of the
    whole tool let sweeping keep it above the table."""
    s = settings or KeyPoseSettings()
    if task == "pound":
        return pound(tool_fn, target_fn, s, variant, tool_grasp)
    if task == "cut":
        return cut(tool_fn, target_fn, s, variant, tool_grasp)
    if task == "lift":
        return lift(tool_fn, tool_grasp, target_fn, s, variant)
    if task == "sweep":
        return sweep(
            tool_fn,
            target_fn,
            s,
            np.array([0.0, 1.0, 0.0]) if sweep_direction is None else sweep_direction,
            variant,
            tool_grasp,
            tool_points,
        )
    if task == "pour":
        return pour(tool_fn, tool_grasp, target_fn, s, variant)
    raise InvalidInputError(
        "task", f"no key poses for task {task!r}; planned tasks: pound, cut, lift, sweep, pour"
    )
