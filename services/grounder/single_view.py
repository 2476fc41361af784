"""The paper's "w/o multi-view" ablation: one observed part mask back-projected through the observed depth
and cleaned by the same DBSCAN as the multi-view fusion (no mesh, no virtual views)."""

from __future__ import annotations

import numpy as np

from services.common.camera import Intrinsics
from services.common.geometry import check_mask, point_normals
from services.grounder.config import FusionSettings
from services.grounder.fusion import fuse_points
from services.grounder.region import Region


def single_view_region(
    point_map: np.ndarray,
    mask: np.ndarray,
    intrinsics: Intrinsics,
    object_diag: float,
    cfg: FusionSettings | None = None,
) -> Region:
    """The "w/o multi-view" ablation: the part mask of the observation, back-projected through the observed
    depth (point_map (H, W, 3), camera frame), then DBSCAN. Area from the pixels' surface footprints."""
    m = check_mask(mask, point_map.shape[:2])
    n = point_normals(point_map)
    z = point_map[..., 2]
    ray = point_map / np.linalg.norm(point_map, axis=-1, keepdims=True)
    cos = np.abs(np.einsum("hwi,hwi->hw", n, ray))
    footprint = z**2 / (intrinsics.fx * intrinsics.fy) / np.maximum(cos, 0.2)
    pts, nrm, area = point_map[m], n[m], footprint[m]
    nrm = np.where(np.isfinite(nrm), nrm, np.array([0.0, 0.0, -1.0]))
    return fuse_points(pts, nrm, object_diag, np.nan_to_num(area), cfg)
