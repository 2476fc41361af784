"""The affordance ``Region``: a part of one object's surface as points, normals, faces, OBB and area."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.common.camera import transform_points
from services.common.geometry import OBB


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

    def thinned(self, voxel: float) -> Region:
        """The same region with at most one point per ``voxel`` m cube (camera frame: the cube's first point
        in the region's order, with its normal): a bounded density for storage and planning. The first point,
        not a mean or the nearest to one, so that float noise in the last digits (parallel reductions)
        changes the choice only for points on a cube's face. The summary (centroid, OBB, area, triangles)
        stays that of every point; ``stats['points_dense']`` says how many there were. ``voxel`` ≤ 0 leaves
        the region as it is."""
        n = len(self.points)
        if voxel <= 0 or n == 0:
            return self
        key = np.floor(self.points / voxel).astype(np.int64)
        _, first = np.unique(key, axis=0, return_index=True)
        keep = np.sort(first)
        out = Region(
            self.points[keep],
            self.normals[keep],
            self.triangle_ids,
            self.centroid,
            self.obb,
            self.area,
            {**self.stats, "points_dense": n, "voxel_m": voxel},
        )
        return out

    def mean_normal(self) -> np.ndarray:
        n = self.normals.mean(axis=0)
        return n / max(np.linalg.norm(n), 1e-12)
