"""The affordance ``Region`` and its geometry: OBB, area, frames, and the IoU metric used by benchmarks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError, cKDTree

from services.common.camera import transform_points


@dataclass
class OBB:
    """Oriented bounding box: ``center`` (3,) m, ``rotation`` (3, 3) columns = box axes, ``extents`` (3,) m
    full side lengths, sorted descending (axis 0 longest, axis 2 shortest)."""

    center: np.ndarray
    rotation: np.ndarray
    extents: np.ndarray

    @classmethod
    def from_points(cls, points: np.ndarray) -> OBB:
        """Minimum-volume OBB axes (trimesh: hull faces × 2-D minimum-area rectangles) of the convex hull,
        extents exact over all points; flat or tiny inputs fall back to a PCA box. Deterministic for a given
        point array (the axes of near-symmetric cross-sections are inherently ambiguous)."""
        p = np.asarray(points, dtype=np.float64)
        try:
            if len(p) < 4:
                raise ValueError("too few points")
            h = p[ConvexHull(p).vertices]
            T, _ = trimesh.bounds.oriented_bounds(h)
            R = np.linalg.inv(T)[:3, :3]
        except (ValueError, RuntimeError, QhullError):
            c0 = p.mean(axis=0)
            _, _, vt = np.linalg.svd(p - c0, full_matrices=False)
            R = vt.T
        local = p @ R
        lo, hi = local.min(0), local.max(0)
        c, e = R @ ((lo + hi) / 2), hi - lo
        order = np.argsort(-e, kind="stable")
        R, e = R[:, order], e[order]
        if np.linalg.det(R) < 0:
            R[:, 2] *= -1
        return cls(c, R, e)

    def transformed(self, T: np.ndarray) -> OBB:
        return OBB(transform_points(T, self.center), T[:3, :3] @ self.rotation, self.extents.copy())

    def to_dict(self) -> dict:
        return {
            "center": self.center.tolist(),
            "rotation": self.rotation.tolist(),
            "extents": self.extents.tolist(),
        }


@dataclass
class Region:
    """A 3D affordance region on one object's surface.

    points / normals (N, 3) float64 in the camera frame (normals: outward face normals, unit);
    triangle_ids (M,) unique faces of the grounded mesh that hold region points (empty for the
    single-view ablation, which has no mesh); centroid (3,); obb; area m² (sum of those triangles'
    areas, or a pixel-footprint estimate without a mesh). ``*_world`` are set when a camera pose is known.
    """

    points: np.ndarray
    normals: np.ndarray
    triangle_ids: np.ndarray
    centroid: np.ndarray
    obb: OBB
    area: float
    stats: dict = field(default_factory=dict)
    points_world: np.ndarray | None = None
    normals_world: np.ndarray | None = None
    obb_world: OBB | None = None

    def with_world(self, T_world_camera: np.ndarray) -> Region:
        """Fill the world-frame fields from ``T_world_camera``."""
        self.points_world = transform_points(T_world_camera, self.points)
        self.normals_world = self.normals @ T_world_camera[:3, :3].T
        self.obb_world = self.obb.transformed(T_world_camera)
        return self

    def mean_normal(self) -> np.ndarray:
        n = self.normals.mean(axis=0)
        return n / max(np.linalg.norm(n), 1e-12)


def sample_surface(
    vertices: np.ndarray, faces: np.ndarray, n: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform surface samples: (n, 3) points and (n,) face index, deterministic per seed."""
    v = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    rng = np.random.default_rng(seed)
    fi = rng.choice(len(faces), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    return np.einsum("ki,kic->kc", w, v[fi]), fi


def region_iou(
    pred_points: np.ndarray,
    gt_vertices: np.ndarray,
    gt_faces: np.ndarray,
    gt_face_mask: np.ndarray,
    tol: float = 0.003,
    n_samples: int = 20000,
    pred_normals: np.ndarray | None = None,
    min_normal_dot: float = 0.3,
) -> float:
    """Area-weighted IoU of a predicted region against ground-truth part faces (same frame, metres).

    The GT surface is sampled area-uniformly; a sample is *true* if its face is in the part and
    *predicted* if a predicted point lies within ``tol`` of it (and, given ``pred_normals``, that point's
    normal agrees with the sample's face normal — so the inside of a 2 mm wall is not credited to a region
    on its outside). IoU = |pred ∧ true| / |pred ∨ true|.
    """
    pts, fi = sample_surface(gt_vertices, gt_faces, n_samples)
    truth = np.asarray(gt_face_mask, bool)[fi]
    if len(pred_points) == 0:
        return 0.0
    tree = cKDTree(pred_points)
    if pred_normals is None:
        d, _ = tree.query(pts, distance_upper_bound=tol)
        pred = np.isfinite(d)
    else:
        v = gt_vertices[gt_faces]
        fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-18)
        d, idx = tree.query(pts, k=8, distance_upper_bound=tol)
        ok = np.isfinite(d)
        agree = np.zeros(ok.shape, bool)
        agree[ok] = np.einsum("ki,ki->k", pred_normals[idx[ok]], fn[fi][np.nonzero(ok)[0]]) >= min_normal_dot
        pred = agree.any(axis=1)
    union = np.count_nonzero(pred | truth)
    return float(np.count_nonzero(pred & truth) / union) if union else 0.0
