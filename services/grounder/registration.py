"""Registration of a reconstructed mesh to the observation (paper §4.2).

The mesh (camera frame) is rendered from the observing camera, giving the partial point map the
camera would see of it (X_M); ICP then aligns X_M to the observed points of the object (X_i).
Initialisation: centroid alignment and a coarse point-to-point ICP, replaced by FPFH features +
RANSAC when its residual stays high. Then (profile "robust") a local multi-start: the coarse pose and
six turns of ±10° about three axes through the object, each refined at the two coarsest scales and
scored by overlap both ways; the best goes on to multi-scale point-to-plane ICP (voxel ×6, ×3, ×1).
Finally X_M is re-rendered at the estimate (the visible side of a stick or a blob depends on the pose)
and the coarse + fine stages run again, twice. The "fast" profile skips the multi-start and re-renders
once.
A registration that fails its thresholds is returned with ``ok = False`` and a reason — callers must
not use it silently.

Measured (``bench/grounding.py``): what is left is mostly pose ambiguity the depth cannot resolve at
2 mm noise — pens and screwdrivers spun about their axis, mugs and buckets whose handle is hidden,
near-round dough — which the VSD column shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from services.common.camera import Intrinsics, pixel_rays
from services.common.errors import InvalidInputError
from services.common.render import RaycastRenderer, RenderMesh
from services.grounder.config import RegistrationSettings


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
    T_mesh_camera: np.ndarray | None = None,
    renderer: RaycastRenderer | None = None,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """(N, 3) points of the mesh surface the camera sees, in the mesh's frame, and with ``with_normals``
    their exact face normals (N, 3) turned towards the camera. The camera sits at ``T_mesh_camera``
    (default: identity, i.e. the mesh is in the camera frame). ``renderer`` reuses a built BVH."""
    K = intrinsics.downscaled(stride)
    T = np.eye(4) if T_mesh_camera is None else np.asarray(T_mesh_camera, dtype=np.float64)
    r = renderer or RaycastRenderer([RenderMesh(vertices, faces, 1)])
    out = r.render(K, [T])
    hit = out.hit[0]
    rays = pixel_rays(K)[hit] * out.depth[0][hit, None].astype(np.float64)  # camera frame
    pts = rays @ T[:3, :3].T + T[:3, 3]
    if not with_normals:
        return pts
    n = r.face_normals[out.triangle[0][hit]]
    n[np.einsum("ij,ij->i", n, pts - T[:3, 3]) > 0] *= -1.0
    return pts, n


def _criteria(
    iterations: int, cfg: RegistrationSettings
) -> o3d.pipelines.registration.ICPConvergenceCriteria:
    return o3d.pipelines.registration.ICPConvergenceCriteria(
        cfg.relative_change, cfg.relative_change, iterations
    )


def _pyramid(
    points: np.ndarray, voxels: list[float], normals: np.ndarray | None = None, max_points: int = 0
) -> list[o3d.geometry.PointCloud]:
    """Voxel-downsampled clouds (m) with unit normals for each voxel size. Given ``normals`` (the mesh's
    exact ones) are averaged into the voxels; otherwise they are estimated per level from the level's own
    points (radius ∝ its voxel: coarse levels average the depth noise over a wider patch) and turned
    towards the camera at the origin. The finest cloud is thinned to ``max_points`` (an even stride over
    its voxels, so big objects cost no more than small ones; 0: no limit)."""
    fine_v = min(voxels)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if normals is not None:
        pcd.normals = o3d.utility.Vector3dVector(normals)
    fine = pcd.voxel_down_sample(fine_v)
    coarser = {v: fine.voxel_down_sample(v) for v in voxels if v != fine_v}
    if max_points and len(fine.points) > max_points:
        keep = np.linspace(0, len(fine.points) - 1, max_points).round().astype(np.int64)
        fine = fine.select_by_index(keep.tolist())
    if normals is None:
        fine.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=fine_v * 3, max_nn=30))
        fine.orient_normals_towards_camera_location(np.zeros(3))
        for v, c in coarser.items():
            c.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=v * 2.5, max_nn=30))
            c.orient_normals_towards_camera_location(np.zeros(3))
    else:
        fine.normalize_normals()
    out = []
    for v in voxels:
        if v == fine_v:
            out.append(fine)
            continue
        c = coarser[v]
        c.normalize_normals()
        out.append(c)
    return out


def _fine(
    src_pyr: list[o3d.geometry.PointCloud],
    tgt_pyr: list[o3d.geometry.PointCloud],
    T: np.ndarray,
    result: o3d.pipelines.registration.RegistrationResult,
    voxel: float,
    coarse: float,
    cfg: RegistrationSettings,
) -> tuple[np.ndarray, o3d.pipelines.registration.RegistrationResult]:
    """The fine stages from ``T`` (4, 4): point-to-plane ICP per scale after the coarsest, then an optional
    generalized-ICP polish at the finest scale, kept only when it fits better."""
    est = o3d.pipelines.registration.TransformationEstimationPointToPlane()
    # Point-to-plane converges fast but can slide along flat objects; point-to-point is the fallback when
    # the plane metric drifts away from the coarse solution or loses inliers.
    p2p = o3d.pipelines.registration.TransformationEstimationPointToPoint(False)
    src, tgt = src_pyr[0], tgt_pyr[0]
    for k, (scale, iters) in enumerate(zip(cfg.scales[1:], cfg.max_iterations[1:], strict=True), start=1):
        v = scale * voxel
        src, tgt = src_pyr[k], tgt_pyr[k]
        crit = _criteria(iters, cfg)
        plane = o3d.pipelines.registration.registration_icp(src, tgt, 2.0 * v, T, est, crit)
        moved = np.linalg.norm(np.asarray(plane.transformation)[:3, 3] - np.asarray(T)[:3, 3])
        if plane.fitness < 0.9 * result.fitness or moved > 2.0 * coarse:
            plane = o3d.pipelines.registration.registration_icp(src, tgt, 2.0 * v, T, p2p, crit)
        result = plane
        T = np.asarray(result.transformation)
    if cfg.gicp_polish:
        v = cfg.scales[-1] * voxel
        gicp = o3d.pipelines.registration.registration_generalized_icp(
            src,
            tgt,
            2.0 * v,
            T,
            o3d.pipelines.registration.TransformationEstimationForGeneralizedICP(),
            _criteria(30, cfg),
        )
        if gicp.fitness >= result.fitness and gicp.inlier_rmse <= result.inlier_rmse * 1.05:
            result, T = gicp, np.asarray(gicp.transformation)
    return T, result


def _score(src, tgt, threshold: float, T: np.ndarray) -> tuple[float, float]:
    """(overlap, −RMSE): overlap = the smaller of the two inlier fractions (mesh → observation and back), so
    a pose that leaves part of the observation unexplained (a stick slid along itself) scores lower."""
    a = o3d.pipelines.registration.evaluate_registration(src, tgt, threshold, T)
    b = o3d.pipelines.registration.evaluate_registration(tgt, src, threshold, np.linalg.inv(T))
    return min(float(a.fitness), float(b.fitness)), -0.5 * float(a.inlier_rmse + b.inlier_rmse)


def _best_start(
    src_pyr: list[o3d.geometry.PointCloud],
    tgt_pyr: list[o3d.geometry.PointCloud],
    T: np.ndarray,
    result: o3d.pipelines.registration.RegistrationResult,
    voxels: list[float],
    pivot: np.ndarray,
    cfg: RegistrationSettings,
) -> tuple[np.ndarray, o3d.pipelines.registration.RegistrationResult]:
    """Local multi-start: ``T`` and T turned by ±``multi_start_deg`` about three axes through the mesh's
    visible centroid ``pivot`` (mesh frame), each refined at the two coarsest scales and scored by
    (overlap, −RMSE) at the second. Near-symmetric blobs, buckets and boxes otherwise stop in a shallow
    valley a few degrees off, where the true pose scores clearly better."""
    from scipy.spatial.transform import Rotation

    c = T[:3, :3] @ pivot + T[:3, 3]  # the pivot in the observation's frame
    starts = [T]
    for axis in np.eye(3):
        for sign in (-1.0, 1.0):
            R = Rotation.from_rotvec(np.radians(sign * cfg.multi_start_deg) * axis).as_matrix()
            D = np.eye(4)
            D[:3, :3], D[:3, 3] = R, c - R @ c
            starts.append(D @ T)
    p2p = o3d.pipelines.registration.TransformationEstimationPointToPoint(False)
    plane = o3d.pipelines.registration.TransformationEstimationPointToPlane()
    crit = _criteria(30, cfg)
    best, best_score = (T, result), _score(src_pyr[1], tgt_pyr[1], 2.0 * voxels[1], T)
    for S in starts:
        r = o3d.pipelines.registration.registration_icp(src_pyr[0], tgt_pyr[0], 2.0 * voxels[0], S, p2p, crit)
        r = o3d.pipelines.registration.registration_icp(
            src_pyr[1], tgt_pyr[1], 2.0 * voxels[1], r.transformation, plane, crit
        )
        sc = _score(src_pyr[1], tgt_pyr[1], 2.0 * voxels[1], np.asarray(r.transformation))
        if sc > best_score:
            best, best_score = (np.asarray(r.transformation), r), sc
    return best


def register(
    vertices: np.ndarray,
    faces: np.ndarray,
    observed: np.ndarray,
    intrinsics: Intrinsics,
    cfg: RegistrationSettings | None = None,
    seed: int = 0,
) -> Registration:
    """Align the mesh (camera frame) to ``observed`` (N, 3) camera-frame points of the same object."""
    cfg = cfg or RegistrationSettings()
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
    renderer = RaycastRenderer([RenderMesh(vertices, faces, 1)])
    source_pts, source_n = visible_points(
        vertices, faces, intrinsics, cfg.render_stride, with_normals=True, renderer=renderer
    )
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
    src_pyr, tgt_pyr = (
        _pyramid(source_pts, voxels, source_n, cfg.max_points),
        _pyramid(observed, voxels, max_points=cfg.max_points),
    )
    src_c, tgt_c = src_pyr[0], tgt_pyr[0]
    crit = _criteria(cfg.max_iterations[0], cfg)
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
    T, result = np.asarray(first.transformation), first
    if cfg.multi_start_deg > 0:
        T, result = _best_start(src_pyr, tgt_pyr, T, result, voxels, source_pts.mean(axis=0), cfg)
    fine_rounds = 1 + cfg.rerender_rounds
    for r in range(fine_rounds):
        if r > 0:
            # Re-render: the part of the mesh the camera sees at the current pose, not at the initial one
            # (a 15° error changes which side of a stick or a blob is visible, which biases ICP).
            pts, nrm = visible_points(
                vertices, faces, intrinsics, cfg.render_stride, True, np.linalg.inv(T), renderer
            )
            if len(pts) < 10:
                break
            src_pyr = _pyramid(pts, voxels, nrm, cfg.max_points)
            # Point-to-point at the coarse scale first: it pins sliding along sticks, which the plane
            # metric leaves free.
            result = o3d.pipelines.registration.registration_icp(
                src_pyr[0], tgt_pyr[0], 2.0 * coarse, T, p2p0, crit
            )
            T = np.asarray(result.transformation)
        T, result = _fine(src_pyr, tgt_pyr, T, result, voxel, coarse, cfg)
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
