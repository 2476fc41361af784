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

    def mean_normal(self) -> np.ndarray:
        n = self.normals.mean(axis=0)
        return n / max(np.linalg.norm(n), 1e-12)
