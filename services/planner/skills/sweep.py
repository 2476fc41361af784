"""Sweep (paper appendix): push the target along the table with the tool's flat part."""

from __future__ import annotations

import numpy as np
import trimesh

from services.common.errors import InvalidInputError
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
    align_with_opposite,
    motion,
    pick,
    shift,
)

LEAD_BLOCK = 24  # key-pose variants per lead: the planner's first 24 lead (sweep_lead_deg), the next 24 not


def clearance_lift(
    tool_points: np.ndarray,
    M: np.ndarray,
    direction: np.ndarray,
    distance: float,
    obstacles: np.ndarray,
    clearance: float,
    table_z: float = 0.0,
    cell: float = 0.005,
) -> float:
    """How far (m, ≥ 0) to raise the tool at pose ``M`` (4, 4) so that, moved ``distance`` along the
    horizontal unit ``direction``, its points (N, 3, world, at rest) pass ``clearance`` above every obstacle
    point (M, 3, world; points within ``cell`` of the table top are ignored) under them. Obstacle heights are
    a ``cell`` grid, each cell the highest point within one cell of it."""
    from scipy.ndimage import maximum_filter

    P = np.asarray(tool_points, dtype=np.float64) @ M[:3, :3].T + M[:3, 3]
    obs = np.asarray(obstacles, dtype=np.float64)
    obs = obs[obs[:, 2] > table_z + cell]
    if not len(obs):
        return 0.0
    path = np.linspace(0.0, distance, max(2, int(np.ceil(distance / cell)) + 1))
    xy = (P[None, :, :2] + path[:, None, None] * np.asarray(direction, dtype=np.float64)[:2]).reshape(-1, 2)
    lo = xy.min(0) - 2 * cell
    shape = np.ceil((xy.max(0) + 2 * cell - lo) / cell).astype(int) + 1
    ij = np.floor((obs[:, :2] - lo) / cell).astype(int)
    inside = np.all((ij >= 0) & (ij < shape), axis=1)
    if not inside.any():
        return 0.0
    H = np.full(shape, -np.inf)
    np.maximum.at(H, (ij[inside, 0], ij[inside, 1]), obs[inside, 2])
    H = maximum_filter(H, size=3, mode="constant", cval=-np.inf)
    k = np.floor((xy - lo) / cell).astype(int)
    need = H[k[:, 0], k[:, 1]] + clearance - np.tile(P[:, 2], len(path))
    return float(max(0.0, need.max()))


def rolls(target: trimesh.Trimesh | None, s: KeyPoseSettings, n: int = 2000) -> bool:
    """Whether the target (world-frame mesh) would roll when pushed: its upper half (above the middle of
    its height) is round, i.e. fewer than ``roll_plane_fraction`` of ``n`` area-uniform surface samples there
    lie within 2 mm of their best plane (RANSAC, seeded) and a sphere fits them to within 15 % of its
    radius. A block's or a sponge's top face holds a third or more of them; a ball's best plane a fifth.
    False without a mesh."""
    if target is None or len(target.faces) == 0 or target.area <= 0:
        return False
    import open3d as o3d

    p, _ = sample_surface(np.asarray(target.vertices), np.asarray(target.faces), n, seed=0)
    z = p[:, 2]
    lo = float(np.percentile(z, 1))
    up = p[z > lo + 0.5 * (float(z.max()) - lo)]
    if len(up) < 50:
        return False
    o3d.utility.random.seed(0)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(up))
    _, inliers = pc.segment_plane(distance_threshold=0.002, ransac_n=3, num_iterations=300)
    if len(inliers) >= s.roll_plane_fraction * len(up):
        return False
    A = np.c_[2 * up, np.ones(len(up))]
    x, *_ = np.linalg.lstsq(A, (up**2).sum(axis=1), rcond=None)
    c = x[:3]
    r = float(np.sqrt(max(x[3] + c @ c, 1e-12)))
    rms = float(np.sqrt(np.mean((np.linalg.norm(up - c, axis=1) - r) ** 2)))
    return rms < 0.15 * r


def lead(R: np.ndarray, lever: np.ndarray, d: np.ndarray, deg: float, side: float = 0.5) -> np.ndarray:
    """``R`` turned about the vertical by ``deg`` so that the tool's far end leads: the grasp → function
    ``lever`` (tool frame as it lies, (3,)), turned by ``R``, gains a component along the horizontal unit
    push direction ``d``. Only for a side push — the lever's horizontal part within ``side`` (cosine) of
    square to ``d``; a push with the tip (or the handle) first is returned as it is."""
    a = (R @ lever) * [1.0, 1.0, 0.0]
    n = float(np.linalg.norm(a))
    if n < 1e-9 or abs(float(a @ d)) / n > side:
        return R
    turn = np.sign(float(np.cross(a, d)[2])) or 1.0
    return about(UP, turn * np.radians(deg)) @ R


def sweep_normal(
    target_fn: RegionGeometry,
    direction: np.ndarray,
    variant: int = 0,
    centred: bool = False,
    tol: float = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """(point (3,), unit normal (3,)), world frame: where the tool pushes the target region along the
    horizontal unit ``direction``: the middle of the face whose normal (smoothed over its neighbours: see
    ``RegionGeometry.smoothed_normals``) best faces against it, with the face's normal; variants take the
    next best points. ``centred`` (a target that rolls): of the points whose normal faces against the direction within
    ``tol`` of the best (cosines), the one nearest the line along the direction through the middle of the
    target's width and height, so the push goes through a ball and does not glance off it, and the normal is
    the direction's opposite, a sphere's there (a reconstructed ball's normals are noisy, and a tool face
    tilted to one of them slid the ball aside); variants take points further from that line."""
    P = target_fn.points
    if not centred:
        S = target_fn.smoothed_normals()
        score = S @ -direction
        order = np.argsort(-score, kind="stable")
        if variant // 8 == 0:
            return _face_centre(P, S, int(order[0]))
        i = order[min(variant // 8, len(order) - 1) * max(1, len(order) // 20)]
        return P[i], S[i]
    score = target_fn.normals @ -direction
    good = np.flatnonzero(score >= score.max() - tol)
    side = np.cross(UP, direction)
    side /= max(float(np.linalg.norm(side)), 1e-12)
    lat, z = P @ side, P[:, 2]
    mid_lat = 0.5 * (np.percentile(lat, 2) + np.percentile(lat, 98))
    mid_z = 0.5 * (np.percentile(z, 2) + np.percentile(z, 98))
    off = np.hypot(lat[good] - mid_lat, z[good] - mid_z)
    order = good[np.argsort(off, kind="stable")]
    i = order[(variant // 8) * max(1, len(order) // 20) % len(order)]
    return P[i], -np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)


def _face_centre(
    P: np.ndarray,
    S: np.ndarray,
    best: int,
    agree_deg: float = 25.0,
    depths: tuple[float, ...] = (0.01, 0.005),
) -> tuple[np.ndarray, np.ndarray]:
    """(point (3,), unit normal (3,)), world frame: the middle of the face the ``best`` point lies on and the
    face's normal. The face is the points whose smoothed normal ``S`` agrees within ``agree_deg`` with the
    face normal and that lie within ``depths`` m of its plane, refitted once per depth; its normal is the
    plane fitted to its points (PCA), which averages a reconstruction's noisy normals over the whole face
    (a sponge's: ±7° per sample, the plane within 1° of the true face), or their mean where the points do
    not span a plane. Pushing a box at the middle of its face drives it straight; at a corner it spins."""
    n, c = S[best], P[best]
    cos = np.cos(np.radians(agree_deg))
    face = np.zeros(len(P), dtype=bool)
    for depth in depths:
        f = (S @ n > cos) & (np.abs((P - c) @ n) <= depth)
        if f.sum() < 3:
            break
        face = f
        Q = P[face]
        c = Q.mean(axis=0)
        m = S[face].mean(axis=0)
        m /= np.linalg.norm(m)
        w, v = np.linalg.eigh(np.cov((Q - c).T))
        plane = v[:, 0] * np.sign(v[:, 0] @ m)
        n = plane if w[1] > 0 and w[0] < 0.3 * w[1] and plane @ m > np.cos(np.radians(30)) else m
    if not face.any():
        return P[best], S[best]
    i = np.flatnonzero(face)[int(np.argmin(np.linalg.norm(P[face] - c, axis=1)))]
    return P[i], n


def sweep(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    direction: np.ndarray = np.array([0.0, 1.0, 0.0]),
    variant: int = 0,
    grasp: RegionGeometry | None = None,
    tool_points: np.ndarray | None = None,
    obstacle_points: np.ndarray | None = None,
    target_mesh: trimesh.Trimesh | None = None,
) -> KeyPosePlan:
    """Pre-sweep: tool function normal opposite the sampled target normal, the tool's function centroid in
    line with the target point along the sweep direction, ``sweep_offset`` back along it from touching;
    post-sweep: along the (horizontal) sweep direction, far enough that the target moves ``sweep_distance``
    (the gap closed first, then the push). A target that :func:`rolls` (``target_mesh``, world) is pushed
    at ``roll_push_speed`` at most (the post-sweep's ``max_speed``, for the motion planner), so it hardly
    runs on after the tool stops, and ``roll_coast`` less far. Default direction: the robot's left (+y).
    With ``tool_points`` (the whole tool, world) the poses are raised so the tool clears the table by
    ``table_clearance``.

    A variant whose function part would pass over the target (its lowest point in the target's top quarter
    or above, once the tool is raised clear of the table) gives way to the next of up to 8 variants that
    does not; when none does, the variant is kept as it is."""
    # About 30 ms a mesh: once per target region and mesh, not once per variant.
    roll = target_fn.memo(("rolls", id(target_mesh), s.roll_plane_fraction), lambda: rolls(target_mesh, s))
    args = (grasp, tool_points, obstacle_points, roll)
    first = _sweep_once(tool_fn, target_fn, s, direction, variant, *args)
    plan = first
    for k in range(1, 8):
        if plan.vectors["reaches_target"]:
            return plan
        plan = _sweep_once(tool_fn, target_fn, s, direction, variant + k, *args)
    return plan if plan.vectors["reaches_target"] else first


def _sweep_once(
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    s: KeyPoseSettings,
    direction: np.ndarray,
    variant: int,
    grasp: RegionGeometry | None,
    tool_points: np.ndarray | None,
    obstacle_points: np.ndarray | None = None,
    roll: bool = False,
) -> KeyPosePlan:
    d = np.asarray(direction, dtype=np.float64) * [1.0, 1.0, 0.0]
    if np.linalg.norm(d) < 1e-9:
        raise InvalidInputError("sweep_direction", "must have a horizontal component")
    d /= np.linalg.norm(d)
    lever = None if grasp is None else tool_fn.centroid - grasp.centroid
    nA, rest = pick(tool_fn.face_normals(lever, toward=d), variant)
    p, ns = sweep_normal(target_fn, d, rest, centred=roll)
    R = align_with_opposite(nA, ns, rest)
    # A ball is touched at one point: no lead. The second block of variants pushes square (the turn can
    # take a long broom's pre-pose out of reach).
    if lever is not None and s.sweep_lead_deg > 0 and not roll and (variant // LEAD_BLOCK) % 2 == 0:
        R = lead(R, lever, d, s.sweep_lead_deg)
    cA = tool_fn.centroid
    reach = float((((tool_fn.points - cA) @ R.T) @ ns).min())  # tool surface closest to the target, along ns
    # Touching at p (the tool's nearest surface on the target's face there), backed off along the push:
    # moving along d, the tool then meets the target at p, whatever the face's slant to d. Backing off
    # along ns instead put a box turned 20° on the tool's edge, 2.5 cm beside its middle, and it spun.
    pre = motion(R, cA, p - reach * ns - s.sweep_offset * d)
    if tool_points is not None:  # the whole tool slides over the table, never into it
        low = float((tool_points @ pre[:3, :3].T + pre[:3, 3])[:, 2].min())
        if low < s.table_z + s.table_clearance:
            pre = shift(pre, (s.table_z + s.table_clearance - low) * UP)
    z0, z1 = float(target_fn.points[:, 2].min()), float(target_fn.points[:, 2].max())
    below = z1 - 0.25 * (z1 - z0)  # the function part must reach the target's lower three quarters

    def reaches(M: np.ndarray) -> bool:
        return float((tool_fn.points @ M[:3, :3].T + M[:3, 3])[:, 2].min()) <= below

    lifted = False
    if tool_points is not None and obstacle_points is not None and len(obstacle_points):
        # Something low lies where the tool comes down and closes in on the target (a knife beside the
        # sponge): pass over it, if the function part still pushes the target's lower three quarters; else
        # leave the poses to fail in planning. Beyond the contact the target moves first, so what lies
        # further along blocks the target too: no lift for it.
        up = clearance_lift(
            tool_points, pre, d, s.sweep_offset, obstacle_points, s.table_clearance, s.table_z
        )
        if up > 0 and reaches(raised := shift(pre, up * UP)):
            pre, lifted = raised, True
    travel = s.sweep_distance + s.sweep_offset - (s.roll_coast if roll else 0.0)
    post = shift(pre, travel * d)
    slow = {"max_speed": s.roll_push_speed} if roll else {}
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
            KeyPose("post-sweep", post, {**con, "moved": travel, **slow}),
        ],
        variant,
        {
            "target_point": p.tolist(),
            "reaches_target": reaches(pre),
            "over_obstacle": lifted,
            "target_rolls": roll,
        },
    )


@skill("sweep")
def plan(inp: SkillInput) -> KeyPosePlan:
    d = np.array([0.0, 1.0, 0.0]) if inp.sweep_direction is None else inp.sweep_direction
    return sweep(
        inp.tool_fn,
        inp.target_fn,
        inp.settings,
        d,
        inp.variant,
        inp.grasp,
        inp.tool_points,
        inp.obstacle_points,
        inp.target_mesh,
    )
