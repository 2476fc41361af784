"""Registration of a reconstructed mesh to the observation (paper §4.2).

The mesh (camera frame) is rendered from the observing camera, giving the partial point map the
camera would see of it (X_M); ICP then aligns X_M to the observed points of the object (X_i).
Initialisation: centroid alignment, refined by FPFH features + RANSAC when the residual after a
coarse ICP stays high; then multi-scale point-to-plane ICP (voxel ×4, ×2, ×1). A registration that
fails its thresholds is returned with ``ok = False`` and a reason — callers must not use it silently.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from services.common.camera import Intrinsics, pixel_rays
from services.common.errors import InvalidInputError
from services.common.render import RaycastRenderer, RenderMesh


@dataclass(frozen=True)
class RegistrationConfig:
    voxel_rel: float = 0.006  # finest voxel as a fraction of the mesh's bounding-box diagonal
    voxel_min: float = 0.001  # m
    scales: tuple[float, ...] = (6.0, 3.0, 1.0)
    max_iterations: tuple[int, ...] = (60, 60, 60)
    global_init: bool = True  # FPFH + RANSAC when the coarse fit is poor
    min_fitness: float = 0.5
    max_rmse_voxels: float = 1.5
    max_correction_rel: float = 0.5  # the correction may not move the mesh by more than this × diagonal
    render_stride: int = 2  # render the mesh at 1/stride resolution for X_M (enough points, 4× cheaper)


@dataclass
class Registration:
    """``T`` (4, 4) maps the mesh (camera frame) onto the observation; ``fitness`` = inlier fraction of
    X_M at the final threshold; ``inlier_rmse`` m; ``ok`` False with ``reason`` when thresholds fail."""

    T: np.ndarray
    fitness: float
    inlier_rmse: float
    ok: bool
    reason: str | None
    n_source: int
    n_target: int
    used_global_init: bool = False

    def to_dict(self) -> dict:
        return {
            "T": self.T.tolist(),
            "fitness": self.fitness,
            "inlier_rmse": self.inlier_rmse,
            "ok": self.ok,
            "reason": self.reason,
            "n_source": self.n_source,
            "n_target": self.n_target,
            "used_global_init": self.used_global_init,
        }


def visible_points(
    vertices: np.ndarray,
    faces: np.ndarray,
    intrinsics: Intrinsics,
    stride: int = 1,
    with_normals: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """(N, 3) camera-frame points of the mesh surface visible from the observing camera (identity pose), and
    with ``with_normals`` their exact face normals (N, 3), turned towards the camera."""
    K = intrinsics.downscaled(stride)
    r = RaycastRenderer([RenderMesh(vertices, faces, 1)])
    out = r.render(K, [np.eye(4)])
    hit = out.hit[0]
    pts = pixel_rays(K)[hit] * out.depth[0][hit, None].astype(np.float64)  # camera at the origin
    if not with_normals:
        return pts
    n = r.face_normals[out.triangle[0][hit]]
    n[np.einsum("ij,ij->i", n, pts) > 0] *= -1.0
    return pts, n


def _pyramid(
    points: np.ndarray, voxels: list[float], normals: np.ndarray | None = None
) -> list[o3d.geometry.PointCloud]:
    """Voxel-downsampled clouds with normals for each voxel size. Given ``normals`` are averaged into the
    voxels; otherwise they are estimated once, on the finest cloud, and averaged into the coarser ones
    (open3d's voxel_down_sample averages them)."""
    fine_v = min(voxels)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if normals is not None:
        pcd.normals = o3d.utility.Vector3dVector(normals)
    fine = pcd.voxel_down_sample(fine_v)
    if normals is None:
        fine.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=fine_v * 3, max_nn=30))
        fine.orient_normals_towards_camera_location(np.zeros(3))
    else:
        fine.normalize_normals()
    out = []
    for v in voxels:
        if v == fine_v:
            out.append(fine)
            continue
        c = fine.voxel_down_sample(v)
        c.normalize_normals()
        out.append(c)
    return out


def register(
    vertices: np.ndarray,
    faces: np.ndarray,
    observed: np.ndarray,
    intrinsics: Intrinsics,
    cfg: RegistrationConfig | None = None,
    seed: int = 0,
) -> Registration:
    """Align the mesh (camera frame) to ``observed`` (N, 3) camera-frame points of the same object."""
    cfg = cfg or RegistrationConfig()
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if faces.ndim != 2 or len(faces) == 0:
        raise InvalidInputError("mesh.faces", "mesh has no faces")
    observed = np.asarray(observed, dtype=np.float64)
    if observed.ndim != 2 or observed.shape[1] != 3:
        raise InvalidInputError("observed", f"expected (N, 3) points, got {observed.shape}")
    observed = observed[np.isfinite(observed).all(axis=1)]
    if len(observed) < 10:
        raise InvalidInputError("observed", f"only {len(observed)} valid observed points (need >= 10)")
    source_pts, source_n = visible_points(vertices, faces, intrinsics, cfg.render_stride, with_normals=True)
    if len(source_pts) < 10:
        return Registration(
            np.eye(4),
            0.0,
            float("inf"),
            False,
            "mesh not visible from the camera",
            len(source_pts),
            len(observed),
        )
    diag = float(np.linalg.norm(vertices.max(0) - vertices.min(0)))
    voxel = max(cfg.voxel_min, cfg.voxel_rel * diag)
    o3d.utility.random.seed(int(seed))
    T = np.eye(4)
    T[:3, 3] = observed.mean(axis=0) - source_pts.mean(axis=0)
    used_global = False
    coarse = cfg.scales[0] * voxel
    voxels = [sc * voxel for sc in cfg.scales]
    src_pyr, tgt_pyr = _pyramid(source_pts, voxels, source_n), _pyramid(observed, voxels)
    src_c, tgt_c = src_pyr[0], tgt_pyr[0]
    est = o3d.pipelines.registration.TransformationEstimationPointToPlane()
    crit = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=cfg.max_iterations[0])
    p2p0 = o3d.pipelines.registration.TransformationEstimationPointToPoint(False)
    first = o3d.pipelines.registration.registration_icp(src_c, tgt_c, 2.0 * coarse, T, p2p0, crit)
    if cfg.global_init and (first.fitness < 0.7 or first.inlier_rmse > 0.6 * coarse):
        feat = o3d.geometry.KDTreeSearchParamHybrid(radius=coarse * 5, max_nn=100)
        fs = o3d.pipelines.registration.compute_fpfh_feature(src_c, feat)
        ft = o3d.pipelines.registration.compute_fpfh_feature(tgt_c, feat)
        ransac = o3d.pipelines.registration.registration_ransac_based_on_feature_matching(
            src_c,
            tgt_c,
            fs,
            ft,
            True,
            1.5 * coarse,
            o3d.pipelines.registration.TransformationEstimationPointToPoint(False),
            3,
            [
                o3d.pipelines.registration.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                o3d.pipelines.registration.CorrespondenceCheckerBasedOnDistance(1.5 * coarse),
            ],
            o3d.pipelines.registration.RANSACConvergenceCriteria(20000, 0.999),
        )
        cand = o3d.pipelines.registration.registration_icp(
            src_c, tgt_c, 2.0 * coarse, ransac.transformation, p2p0, crit
        )
        if cand.fitness > first.fitness or (
            cand.fitness == first.fitness and cand.inlier_rmse < first.inlier_rmse
        ):
            first, used_global = cand, True
    T = first.transformation
    result = first
    # Fine stages: point-to-plane converges fast but can slide along flat objects; point-to-point is the
    # fallback when the plane metric drifts away from the coarse solution or loses inliers.
    p2p = o3d.pipelines.registration.TransformationEstimationPointToPoint(False)
    src, tgt = src_c, tgt_c
    for k, (scale, iters) in enumerate(zip(cfg.scales[1:], cfg.max_iterations[1:], strict=True), start=1):
        v = scale * voxel
        src, tgt = src_pyr[k], tgt_pyr[k]
        crit = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=iters)
        plane = o3d.pipelines.registration.registration_icp(src, tgt, 2.0 * v, T, est, crit)
        moved = np.linalg.norm(np.asarray(plane.transformation)[:3, 3] - np.asarray(T)[:3, 3])
        if plane.fitness < 0.9 * result.fitness or moved > 2.0 * coarse:
            plane = o3d.pipelines.registration.registration_icp(src, tgt, 2.0 * v, T, p2p, crit)
        result = plane
        T = result.transformation
    # Final polish: generalized ICP (plane-to-plane) at the finest scale, kept only if it fits better.
    v = cfg.scales[-1] * voxel
    gicp = o3d.pipelines.registration.registration_generalized_icp(
        src,
        tgt,
        2.0 * v,
        T,
        o3d.pipelines.registration.TransformationEstimationForGeneralizedICP(),
        o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=30),
    )
    if gicp.fitness >= result.fitness and gicp.inlier_rmse <= result.inlier_rmse * 1.05:
        result, T = gicp, gicp.transformation
    T = np.asarray(T)
    reason = None
    shift = float(np.linalg.norm(T[:3, :3] @ source_pts.mean(0) + T[:3, 3] - source_pts.mean(0)))
    if not np.isfinite(T).all():
        reason = "ICP diverged (non-finite transform)"
    elif result.fitness < cfg.min_fitness:
        reason = f"fitness {result.fitness:.2f} < {cfg.min_fitness}"
    elif result.inlier_rmse > cfg.max_rmse_voxels * voxel:
        reason = (
            f"inlier RMSE {result.inlier_rmse * 1000:.1f} mm > {cfg.max_rmse_voxels * voxel * 1000:.1f} mm"
        )
    elif shift > cfg.max_correction_rel * diag:
        reason = f"correction moves the mesh {shift:.3f} m (> {cfg.max_correction_rel} x its size)"
    return Registration(
        T,
        float(result.fitness),
        float(result.inlier_rmse),
        reason is None,
        reason,
        len(source_pts),
        len(observed),
        used_global,
    )
