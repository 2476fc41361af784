"""Classical reconstruction from the observed partial points alone (the embedded default and the
"no learned reconstruction" reference).

Method: the table (support plane) is fitted by RANSAC to the observed points in a ring around the
mask; every observed point of the object is extruded down to that plane (columns of points every
``layer`` metres); the column points the depth image sees through are carved away (free-space
carving: a point in front of what the camera saw along its ray, by more than ``carve_margin``, lies in
seen empty space); an alpha shape of what remains (open3d) gives the mesh. This recovers what a single
view implies for a tabletop object — its visible surface, and solid under it wherever the camera could
not see — and nothing more: the far side of an object is a straight extrusion of its visible
silhouette, concavities open away from the camera are filled, overhangs stay solid down to the table
where the camera cannot see under them (a handle's opening seen edge-on), and thin parts under the
alpha radius may break up. Without a support plane
(fewer than ``min_ring_points`` table points), the visible points alone are meshed.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d
from scipy import ndimage
from scipy.spatial import ConvexHull

from services.common.camera import Intrinsics, project
from services.common.errors import InvalidInputError
from services.common.geometry import orient_outward
from services.reconstructor.backends.base import Reconstruction


class ClassicalReconstructor:
    name = "classical"
    serves_images = True

    @classmethod
    def from_settings(cls, cfg) -> ClassicalReconstructor:
        return cls()

    def for_observation(self, obs) -> ClassicalReconstructor:
        return self

    def __init__(
        self,
        voxel: float = 0.003,
        alpha_voxels: float = 3.0,
        layer: float = 0.004,
        ring_px: tuple[int, int] = (4, 16),
        min_ring_points: int = 60,
        carve_margin: float = 0.005,
        carve_px: int = 1,
    ) -> None:
        self.voxel, self.alpha_voxels, self.layer = voxel, alpha_voxels, layer
        self.ring_px, self.min_ring_points = ring_px, min_ring_points
        self.carve_margin, self.carve_px = carve_margin, carve_px

    def seen_free(self, points: np.ndarray, point_map: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """(N,) bool: True for points (N, 3, camera frame, m) the depth image shows to be empty space: each
        lies more than ``carve_margin`` in front of the nearest depth the camera saw within ``carve_px``
        pixels of its projection (the nearest, so an object's silhouette edge is never carved). Pixels
        without depth and points outside the image count as unseen (kept)."""
        P = np.asarray(points, dtype=np.float64)
        z = point_map[..., 2].astype(np.float64)
        z = np.where(np.isfinite(z), z, -np.inf)  # no depth: never evidence of free space
        if self.carve_px > 0:
            z = ndimage.minimum_filter(z, size=2 * self.carve_px + 1, mode="nearest")
        free = np.zeros(len(P), bool)
        front = np.flatnonzero(P[:, 2] > 1e-6)
        uv = np.round(project(intrinsics, P[front])).astype(np.int64)
        ok = (
            (uv[:, 0] >= 0) & (uv[:, 0] < intrinsics.width) & (uv[:, 1] >= 0) & (uv[:, 1] < intrinsics.height)
        )
        idx, uv = front[ok], uv[ok]
        free[idx] = z[uv[:, 1], uv[:, 0]] > P[idx, 2] + self.carve_margin
        return free

    def support_plane(self, point_map: np.ndarray, mask: np.ndarray, seed: int) -> np.ndarray | None:
        """(4,) plane (n, d) with n·x + d = 0, n unit and pointing towards the camera; None if not found."""
        outer = ndimage.binary_dilation(mask, iterations=self.ring_px[1])
        inner = ndimage.binary_dilation(mask, iterations=self.ring_px[0])
        ring = point_map[outer & ~inner]
        ring = ring[np.isfinite(ring).all(axis=1)]
        if len(ring) < self.min_ring_points:
            return None
        o3d.utility.random.seed(int(seed))
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(ring))
        plane, inliers = pcd.segment_plane(distance_threshold=0.004, ransac_n=3, num_iterations=300)
        if len(inliers) < 0.5 * len(ring):
            return None
        plane = np.asarray(plane, dtype=np.float64)
        plane /= np.linalg.norm(plane[:3])
        if plane[3] < 0:  # camera at the origin must be on the positive side: n·0 + d > 0
            plane = -plane
        return plane

    def reconstruct(
        self, rgb: np.ndarray, point_map: np.ndarray, mask: np.ndarray, intrinsics: Intrinsics, seed: int = 0
    ) -> Reconstruction:
        pm = np.asarray(point_map, dtype=np.float64)
        if pm.shape != (intrinsics.height, intrinsics.width, 3):
            raise InvalidInputError("point_map", f"shape {pm.shape} does not match intrinsics")
        m = np.asarray(mask, bool)
        if m.shape != pm.shape[:2]:
            raise InvalidInputError("mask", f"shape {m.shape} does not match the point map {pm.shape[:2]}")
        pts = pm[m]
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts) < 30:
            raise InvalidInputError("mask", f"only {len(pts)} masked pixels have depth (need >= 30)")
        plane = self.support_plane(pm, m, seed)
        cloud = [pts]
        if plane is not None:
            n, d = plane[:3], plane[3]
            h = pts @ n + d  # height above the table (> 0)
            h = np.clip(h, 0.0, None)
            steps = int(np.ceil(h.max() / self.layer))
            for j in range(1, steps + 1):
                f = min(1.0, j * self.layer / max(h.max(), 1e-9))
                sel = h * f <= h  # every point: columns of equal relative spacing
                cloud.append(pts[sel] - (h[sel] * f)[:, None] * n)
        allp = np.concatenate(cloud)
        carved = 0
        if len(cloud) > 1:  # the observed points themselves are never in front of what was seen
            free = self.seen_free(allp, pm, intrinsics)
            carved = int(free.sum())
            allp = allp[~free]
        # Voxel grows with the object so a book costs about what a spoon does (≈ 4–8k points).
        diag = float(np.linalg.norm(allp.max(0) - allp.min(0)))
        voxel = max(self.voxel, diag / 70.0)
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(allp)).voxel_down_sample(voxel)
        mesh = None
        if len(pcd.points) >= 4:
            level = o3d.utility.get_verbosity_level()
            o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)  # alpha shapes warn per tetra
            try:
                mesh = o3d.geometry.TriangleMesh.create_from_point_cloud_alpha_shape(
                    pcd, self.alpha_voxels * voxel
                )
            except RuntimeError:
                mesh = None
            finally:
                o3d.utility.set_verbosity_level(level)
        method = "alpha shape of the observed points extruded to the support plane, seen free space carved"
        if mesh is None or len(mesh.triangles) == 0:
            hull = ConvexHull(np.asarray(pcd.points))
            V, F = np.asarray(pcd.points), hull.simplices
            method = "convex hull (alpha shape failed)"
        else:
            mesh.remove_degenerate_triangles()
            mesh.remove_unreferenced_vertices()
            V, F = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
        # Neither the alpha shape nor the hull winds its triangles consistently: every normal downstream
        # (grasp rays, contact faces, regions) needs them outward.
        F, flipped = orient_outward(V, F)
        meta = {
            "oracle": False,
            "method": method,
            "support_plane": None if plane is None else plane.tolist(),
            "observed_points": len(pts),
            "carved_points": carved,
            "voxel": voxel,
            "faces_reoriented": flipped,
        }
        return Reconstruction(V, F, self.name, meta)
