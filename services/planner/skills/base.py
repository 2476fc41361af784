"""The vocabulary of every skill: world-frame region geometry, key poses, and the rotation helpers.

Object-level key poses for pound, cut, lift, sweep and pour (paper appendix, "Low-Level Skill
Implementation"), computed from the three affordance regions in the world frame (z up, metres).

A key pose is a rigid motion ``M`` (4×4) of the tool from where it lies now: the tool at the key pose
is ``M · (tool now)``, so ``T_world_ee(key) = M · T_world_ee(grasp)`` for a grasp planned on the tool
as it lies (equivalently ``T_world_tool(key) · T_tool_ee(grasp)`` with the tool frame = its current
placement).

Normals: region normals are the reconstructed mesh's outward face normals. A region's normal is their
area-weighted mean (unit); for a thin region where that mean nearly cancels, the OBB axis closest to it is
used, signed like the mean; for a closed region (a whole object, mean ≈ 0) the OBB axis closest to vertical,
signed up: the side a tool can come from when the object stands on the table.

Ambiguities — which of two OBB directions, the free rotation about an aligned axis, which sample on a
region — are resolved deterministically for ``variant = 0`` and enumerated by ``variant = 1, 2, …``,
which the planner uses when it resamples.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh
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
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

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
        if np.linalg.norm(m) < 0.1:  # a closed region (a whole object): its accessible side faces up
            a = axes[int(np.argmax(np.abs(axes[:, 2])))]
            return a if a[2] >= 0 else -a
        a = axes[int(np.argmax(np.abs(axes @ m)))]
        return a if a @ m >= 0 else -a

    def approach_normals(self) -> list[np.ndarray]:
        """Directions a tool may come from, best first: the region's normal; for a closed region (a whole
        object on the table) also its four horizontal OBB sides, for when the way from above is blocked."""
        n = self.normal()
        if np.linalg.norm(self.normals.mean(axis=0)) >= 0.1:
            return [n]
        sides = [a for a in self.obb.rotation.T if abs(a[2]) < 0.5]
        return [n, *[sg * a for a in sides for sg in (1.0, -1.0)]]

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

    def pieces(self, gap: float = 0.015, min_share: float = 0.1) -> list[RegionGeometry]:
        """The region's separate pieces — points closer than ``gap`` m are one piece; pieces with fewer than
        ``min_share`` of the points are dropped — nearest to the robot base (the world origin, horizontally)
        first; ``[self]`` when it is one piece (a pot's two handles are two pieces, a mug's one). Computed
        once per region and arguments (every key-pose variant of a plan asks again)."""
        return self.memo(("pieces", gap, min_share), lambda: self._split(gap, min_share))

    def smoothed_normals(self, radius: float = 0.015, agree_deg: float = 25.0, k: int = 32) -> np.ndarray:
        """(N, 3) unit normals, world frame: each point's normal averaged over its ``k`` nearest neighbours
        within ``radius`` m whose normals agree with it within ``agree_deg`` (twice, the second pass against
        the first's mean), so a face's normal is its points' consensus, not one noisy sample's — a
        reconstructed sponge's best-facing sample pointed 14° off its face. A neighbour across an edge
        (another face) disagrees and is left out. Computed once per region."""
        return self.memo(("smoothed", radius, agree_deg, k), lambda: self._smooth(radius, agree_deg, k))

    def _smooth(self, radius: float, agree_deg: float, k: int) -> np.ndarray:
        from scipy.spatial import cKDTree

        P, N = self.points, self.normals
        # Missing neighbours (beyond radius, or fewer than k points) come back at distance inf, index len(P).
        dist, idx = cKDTree(P).query(P, k=max(k, 2), distance_upper_bound=radius)
        ok = np.isfinite(dist)
        idx = np.where(ok, idx, 0)
        nb = N[idx]  # (N, k, 3)
        cos = np.cos(np.radians(agree_deg))
        m = N
        for _ in range(2):
            w = ok & (np.einsum("nkd,nd->nk", nb, m) > cos)
            s = np.einsum("nk,nkd->nd", w.astype(np.float64), nb)
            norm = np.linalg.norm(s, axis=1, keepdims=True)
            m = np.where(norm > 1e-9, s / np.maximum(norm, 1e-12), m)
        return m

    def memo(self, key: tuple, make: Callable[[], Any]) -> Any:
        """``make()`` computed once per region and ``key`` — for what every key-pose variant asks again."""
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]

    def _split(self, gap: float, min_share: float) -> list[RegionGeometry]:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        step = max(1, len(self.points) // 2000)  # label a subsample, then every point by its nearest
        sub = self.points[::step]
        if len(sub) < 2:
            return [self]
        tree = cKDTree(sub)
        pairs = tree.query_pairs(gap, output_type="ndarray")
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(sub), len(sub)))
        n, lab_sub = connected_components(graph, directed=False)
        if n == 1:
            return [self]
        lab = lab_sub[tree.query(self.points)[1]]
        out = [
            RegionGeometry.from_points(self.points[lab == k], self.normals[lab == k])
            for k in range(n)
            if (lab == k).mean() >= min_share
        ]
        if len(out) <= 1:
            return [self]
        return sorted(out, key=lambda r: float(np.linalg.norm(r.centroid[:2])))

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


def about(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` rad about ``axis``."""
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()


def motion(R: np.ndarray, pivot: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(4, 4) motion rotating by R about ``pivot`` and moving the pivot to ``target``."""
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = target - R @ pivot
    return M


def shift(M: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``M`` followed by a translation ``d`` (m)."""
    out = M.copy()
    out[:3, 3] += d
    return out


def spin(variant: int) -> float:
    """Free rotation about an aligned axis: 0, 90°, 180°, 270°, then 45° steps."""
    return float(np.radians([0, 90, 180, 270, 45, 135, 225, 315][variant % 8]))


def sign(variant: int, bit: int) -> float:
    """−1 when bit ``bit`` of ``variant`` is set, else +1."""
    return -1.0 if (variant >> bit) & 1 else 1.0


def align_with_opposite(tool_dir: np.ndarray, target_normal: np.ndarray, variant: int) -> np.ndarray:
    """R with R·tool_dir = −target_normal, then spun about target_normal by the variant's angle."""
    R = rotation_between(tool_dir, -target_normal)
    return about(target_normal, spin(variant)) @ R


def pick(cands: list[np.ndarray], variant: int) -> tuple[np.ndarray, int]:
    """Candidate ``variant % n`` and the remaining variant index for the other ambiguities."""
    return cands[variant % len(cands)], variant // len(cands)


@dataclass
class SkillInput:
    """What a skill is computed from (world frame, metres): the three regions, the settings, the variant
    (which ambiguity to resolve how), the sweep direction (unit, horizontal; default +y), the whole tool's
    points (N, 3) for table clearance, the other objects' points (M, 3) to pass over and the whole target's
    mesh, where its sockets open."""

    grasp: RegionGeometry
    tool_fn: RegionGeometry
    target_fn: RegionGeometry
    settings: KeyPoseSettings
    variant: int = 0
    sweep_direction: np.ndarray | None = None
    tool_points: np.ndarray | None = None
    obstacle_points: np.ndarray | None = None  # (M, 3) world points of the other objects (sweeping over them)
    target_mesh: trimesh.Trimesh | None = None  # the whole target, world frame (where its sockets open)
