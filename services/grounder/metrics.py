"""Evaluation metrics for grounding and registration (used by tests and benchmarks)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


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
