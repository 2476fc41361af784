"""From this system's output (a fused 3D region) to each benchmark's kind of prediction.

- **2D heat map** (AGD20K): the region's points (camera frame) are projected with the observing camera's
  intrinsics; with a depth image only the points the camera sees are kept (a point counts when it is at most
  ``visible_tol`` behind the observed surface at its pixel); each pixel a kept point lands on is set
  (occupancy, not counts, so point density and viewing angle do not weigh in); the occupancy is blurred with
  a Gaussian of ``sigma_px`` pixels and scaled to [0, 1]. AGD20K's maps are themselves blurred keypoint
  heat maps, which is why a blurred footprint, not a hard mask, is the fair prediction.
- **2D mask** (the scene-kit benchmark's IoU): the same visible occupancy, closed by one pixel so the gaps
  between projected points do not count as misses.
- **Per-point scores** (PIAD): for every point of a given cloud, ``exp(−d² / (2σ²))`` with ``d`` its distance
  to the nearest region point and ``σ = sigma_rel`` × the cloud's bounding-box diagonal (PIAD's clouds are
  normalised to the unit sphere; 2 % of the diagonal is about the spacing of its 2048 points).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from services.common.camera import Intrinsics, project
from services.common.errors import InvalidInputError


def visible_pixels(
    points: np.ndarray, intrinsics: Intrinsics, depth: np.ndarray | None = None, visible_tol: float = 0.01
) -> np.ndarray:
    """(H, W) bool: pixels that a camera-frame point (N, 3, metres) projects onto, seen by the camera."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1) & (p[:, 2] > 1e-6)]
    H, W = intrinsics.height, intrinsics.width
    out = np.zeros((H, W), bool)
    if len(p) == 0:
        return out
    uv = np.rint(project(intrinsics, p)).astype(np.int64)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
    uv, z = uv[inside], p[inside, 2]
    if depth is not None:
        d = np.asarray(depth, dtype=np.float64)
        if d.shape != (H, W):
            raise InvalidInputError("depth", f"shape {d.shape} does not match the intrinsics {H}x{W}")
        obs = d[uv[:, 1], uv[:, 0]]
        seen = ~np.isfinite(obs) | (obs <= 0) | (z <= obs + visible_tol)
        uv = uv[seen]
    out[uv[:, 1], uv[:, 0]] = True
    return out


def region_mask(
    points: np.ndarray, intrinsics: Intrinsics, depth: np.ndarray | None = None, visible_tol: float = 0.01
) -> np.ndarray:
    """(H, W) bool mask of the region as the camera sees it (visible occupancy, closed by one pixel)."""
    occ = visible_pixels(points, intrinsics, depth, visible_tol)
    return ndimage.binary_closing(occ, structure=np.ones((3, 3), bool)) | occ


def region_heatmap(
    points: np.ndarray,
    intrinsics: Intrinsics,
    depth: np.ndarray | None = None,
    sigma_px: float = 4.0,
    visible_tol: float = 0.01,
) -> np.ndarray:
    """(H, W) float heat map in [0, 1] of a camera-frame region (see the module docstring)."""
    occ = visible_pixels(points, intrinsics, depth, visible_tol).astype(np.float64)
    heat = ndimage.gaussian_filter(occ, sigma=sigma_px, mode="constant") if sigma_px > 0 else occ
    top = float(heat.max())
    return heat / top if top > 0 else heat


def point_scores(
    cloud: np.ndarray, region_points: np.ndarray, sigma: float | None = None, sigma_rel: float = 0.02
) -> np.ndarray:
    """(M,) scores in [0, 1] of the cloud's points (M, 3) for a region (N, 3) in the same frame."""
    c = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(region_points, dtype=np.float64).reshape(-1, 3)
    r = r[np.isfinite(r).all(axis=1)]
    if len(c) == 0:
        raise InvalidInputError("cloud", "has no points")
    if len(r) == 0:
        return np.zeros(len(c))
    s = sigma if sigma is not None else sigma_rel * float(np.linalg.norm(c.max(0) - c.min(0)))
    if s <= 0:
        raise InvalidInputError("sigma", f"must be > 0, got {s}")
    d, _ = cKDTree(r).query(c)
    return np.exp(-(d**2) / (2 * s * s))
