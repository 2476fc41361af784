"""Evaluation metrics for grounding and registration (used by tests and benchmarks)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from services.common.geometry import sample_surface


def _symmetry_rotations(symmetry: str | None) -> list[np.ndarray]:
    rz = [Rotation.from_euler("z", a, degrees=True).as_matrix() for a in range(0, 360, 1)]
    if symmetry is None:
        return [np.eye(3)]
    if symmetry == "z":
        return rz
    if symmetry == "x":
        return [Rotation.from_euler("x", a, degrees=True).as_matrix() for a in range(0, 360, 1)]
    if symmetry == "z2":
        return [np.eye(3), np.diag([-1.0, -1.0, 1.0])]
    if symmetry == "d2":
        return [np.eye(3), np.diag([-1.0, -1.0, 1.0]), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]
    if symmetry == "full":
        return []
    raise ValueError(f"unknown symmetry {symmetry!r}")


def pose_error(
    E: np.ndarray, T_camera_object: np.ndarray, object_vertices: np.ndarray, symmetry: str | None = None
) -> tuple[float, float]:
    """Residual of a correction ``E`` (4, 4, camera frame) that should be the identity.

    Returns (rotation error in degrees, modulo the object's proper symmetries; translation error of the
    object's centroid in metres). ``T_camera_object`` places ``object_vertices`` (object frame).
    """
    c_obj = object_vertices.mean(axis=0)
    c = T_camera_object[:3, :3] @ c_obj + T_camera_object[:3, 3]
    trans = float(np.linalg.norm(E[:3, :3] @ c + E[:3, 3] - c))
    R_co = T_camera_object[:3, :3]
    R_err = R_co.T @ E[:3, :3] @ R_co  # the error expressed in the object frame
    syms = _symmetry_rotations(symmetry)
    if not syms:
        return 0.0, trans
    angles = [Rotation.from_matrix(R_err @ S).magnitude() for S in syms]
    return float(np.degrees(min(angles))), trans


def visible_surface_discrepancy(
    depth_est: np.ndarray,
    depth_gt: np.ndarray,
    depth_scene: np.ndarray,
    tau: float = 0.005,
    delta: float = 0.015,
) -> float:
    """VSD (Hodaň et al., ECCV 2016), the pose error that ignores what the camera cannot see.

    ``depth_est``/``depth_gt`` (H, W) m: the object rendered alone at the estimated / true pose (0 = no
    hit); ``depth_scene`` (H, W) m: the observed depth (0 = missing). A pixel is visible in a rendering
    when it hits and is not behind the scene by more than ``delta``; the error is the fraction of the
    union of the two visible sets where one is missing or the depths differ by more than ``tau``.
    0 = identical visible surfaces, 1 = no overlap. A spin of a pen about its own axis scores ~0 here
    while its rotation error is large: the two views of it are indistinguishable.
    """
    est, gt, scene = (np.asarray(a, dtype=np.float64) for a in (depth_est, depth_gt, depth_scene))
    if not (est.shape == gt.shape == scene.shape) or est.ndim != 2:
        raise ValueError(
            f"depth maps must share one (H, W) shape, got {est.shape}, {gt.shape}, {scene.shape}"
        )
    far = np.where(scene > 0, scene, np.inf)
    v_est = (est > 0) & (est <= far + delta)
    v_gt = (gt > 0) & (gt <= far + delta)
    union = v_est | v_gt
    if not union.any():
        return 1.0
    good = v_est & v_gt & (np.abs(est - gt) < tau)
    return float(1.0 - good.sum() / union.sum())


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
