"""Multi-view back-projection and fusion (paper §4.2): masks → surface points → union → DBSCAN → Region.

``backproject`` turns each view's binary part mask into the exact surface points of its masked pixels
(barycentric interpolation of the hit triangle, float64) with their triangle ids and outward face
normals. ``fuse`` takes the union over views, clusters it with DBSCAN (on a voxel grid of eps/2, then
mapped back to the points: DBSCAN on raw points does not scale) and keeps the largest cluster.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import DBSCAN

from services.common.errors import InvalidInputError
from services.common.geometry import OBB
from services.common.render import RaycastRenderer, RenderResult
from services.grounder.config import FusionSettings
from services.grounder.region import Region


class FusionError(InvalidInputError):
    """The masks give no usable surface points."""


def backproject(renderer: RaycastRenderer, views: RenderResult, masks: np.ndarray) -> tuple[np.ndarray, ...]:
    """Masked pixels of every view → (points (N, 3), normals (N, 3), triangle ids (N,), view index (N,)).

    ``masks`` (K, H, W) bool must match the views; pixels that hit nothing are ignored. Frame: the
    renderer's (the mesh frame).
    """
    masks = np.asarray(masks)
    if masks.shape != views.triangle.shape:
        raise InvalidInputError(
            "masks", f"shape {masks.shape} does not match the views {views.triangle.shape}"
        )
    sel = masks.astype(bool) & (views.triangle >= 0)
    k, ys, xs = np.nonzero(sel)
    tri = views.triangle[k, ys, xs].astype(np.int64)
    uv = views.bary[k, ys, xs].astype(np.float64)
    v = renderer.vertices[renderer.faces[tri]]  # (N, 3, 3)
    pts = (1.0 - uv[:, :1] - uv[:, 1:]) * v[:, 0] + uv[:, :1] * v[:, 1] + uv[:, 1:] * v[:, 2]
    return pts, renderer.face_normals[tri], tri, k


def largest_cluster(
    points: np.ndarray, eps: float, min_samples: int = 3, min_ratio: float = 1.0
) -> tuple[np.ndarray, int]:
    """(N,) bool of the points in the largest DBSCAN cluster (plus any cluster with at least ``min_ratio``
    of its points), and the number of clusters found.

    DBSCAN runs on the occupied voxels of size eps/2 (weighted by their point counts), so its cost
    depends on the region's extent, not on the number of pixels.
    """
    if len(points) == 0:
        return np.zeros(0, bool), 0
    voxel = eps / 2.0
    cells = np.floor(points / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    dims = cells.max(axis=0) + 1
    keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]  # one int64 per voxel: fast unique
    uniq, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    first = np.zeros(len(uniq), dtype=np.int64)
    first[inverse[::-1]] = np.arange(len(points) - 1, -1, -1)
    centres = (cells[first] + 0.5) * voxel
    labels = DBSCAN(eps=eps, min_samples=min_samples).fit(centres, sample_weight=counts).labels_
    valid = labels >= 0
    if not valid.any():
        return np.zeros(len(points), bool), 0
    sizes = np.bincount(labels[valid], weights=counts[valid])
    keep = np.flatnonzero(sizes >= min(1.0, min_ratio) * sizes.max() - 1e-9)
    return np.isin(labels[inverse], keep), int(labels.max() + 1)


def make_region(
    points: np.ndarray,
    normals: np.ndarray,
    triangle_ids: np.ndarray,
    face_areas: np.ndarray | None,
    stats: dict,
) -> Region:
    """Assemble a Region (centroid, OBB, area) from its points; ``face_areas`` indexes ``triangle_ids``."""
    tri = np.unique(triangle_ids) if len(triangle_ids) else np.zeros(0, np.int64)
    area = (
        float(face_areas[tri].sum()) if face_areas is not None and len(tri) else float(stats.get("area", 0.0))
    )
    n = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    return Region(points, n, tri, points.mean(axis=0), OBB.from_points(points), area, stats)


def fuse(
    renderer: RaycastRenderer, views: RenderResult, masks: np.ndarray, cfg: FusionSettings | None = None
) -> Region:
    """Back-project ``masks`` (K, H, W) onto the rendered mesh, union, DBSCAN, keep the largest cluster."""
    cfg = cfg or FusionSettings()
    pts, nrm, tri, view = backproject(renderer, views, masks)
    if len(pts) == 0:
        raise FusionError("masks", "no masked pixel hits the mesh in any view")
    diag = float(np.linalg.norm(renderer.vertices.max(0) - renderer.vertices.min(0)))
    stats = {"raw_points": len(pts), "views_used": len(np.unique(view)), "clusters": 1}
    if cfg.dbscan:
        keep, n_clusters = largest_cluster(pts, cfg.eps_rel * diag, cfg.min_samples, cfg.min_cluster_ratio)
        if not keep.any():
            raise FusionError("masks", "DBSCAN found no cluster (masks too sparse)")
        pts, nrm, tri = pts[keep], nrm[keep], tri[keep]
        stats["clusters"] = n_clusters
    stats["points"] = len(pts)
    return make_region(pts, nrm, tri, renderer.face_areas, stats)


def fuse_points(
    points: np.ndarray,
    normals: np.ndarray,
    object_diag: float,
    pixel_area: np.ndarray | None = None,
    cfg: FusionSettings | None = None,
) -> Region:
    """Single-view ablation: DBSCAN on observed (back-projected depth) points of one part mask."""
    cfg = cfg or FusionSettings()
    ok = np.isfinite(points).all(axis=1)
    points, normals = points[ok], normals[ok]
    if len(points) == 0:
        raise FusionError("mask", "no masked pixel has valid depth")
    stats = {"raw_points": len(points), "views_used": 1, "clusters": 1}
    if cfg.dbscan:
        keep, n = largest_cluster(points, cfg.eps_rel * object_diag, cfg.min_samples, cfg.min_cluster_ratio)
        if not keep.any():
            raise FusionError("mask", "DBSCAN found no cluster")
        points, normals = points[keep], normals[keep]
        if pixel_area is not None:
            pixel_area = pixel_area[ok][keep]
        stats["clusters"] = n
    stats["points"] = len(points)
    stats["area"] = float(pixel_area.sum()) if pixel_area is not None else 0.0
    return make_region(points, normals, np.zeros(0, np.int64), None, stats)
