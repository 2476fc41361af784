"""Adapter for Meta's SAM 3D Objects (``sam3d_objects``): GPU-only (≥ 32 GB), not installable from PyPI.

Install on a GPU server from Meta's repository (see README, "Real models"), then set
``RECONSTRUCTOR_BACKEND=sam3d`` and ``RECONSTRUCTOR_SAM3D_CONFIG=/models/sam3d/pipeline.yaml``.
Nothing downloads weights at run time: the config must point at local checkpoints.

SAM 3D is called as ``Inference(config)(image, mask, seed=..., pointmap=...)``. Its conventions, handled
by the pure functions below (unit-tested on the CPU):

- the point map it takes is in PyTorch3D camera axes (x left, y up, z forward) — the OpenCV point map
  times diag(−1, −1, 1) — with NaN where depth is missing;
- it returns the mesh in a local frame and the local→camera pose as ``rotation`` (quaternion w, x, y,
  z), ``translation`` and a uniform ``scale``: p_cam = s · R · p_local + t, in PyTorch3D axes;
- its GLB export is additionally rotated from z-up to y-up (x, y, z) → (x, z, −y).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from services.common.camera import Intrinsics
from services.common.errors import InvalidInputError
from services.reconstructor.backends.base import Reconstruction

OPENCV_TO_PYTORCH3D = np.diag([-1.0, -1.0, 1.0])
# GLB export: z-up → y-up, i.e. (x, y, z) ↦ (x, z, −y). Its inverse undoes it.
GLB_Y_UP_FROM_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def to_pytorch3d_pointmap(point_map: np.ndarray) -> np.ndarray:
    """(H, W, 3) OpenCV camera-frame points (NaN or z ≤ 0 = missing) → float32 PyTorch3D axes, NaN missing."""
    pm = np.asarray(point_map, dtype=np.float64)
    if pm.ndim != 3 or pm.shape[2] != 3:
        raise InvalidInputError("point_map", f"expected (H, W, 3), got {pm.shape}")
    missing = ~np.isfinite(pm).all(axis=2) | (np.nan_to_num(pm[..., 2]) <= 0)
    out = pm @ OPENCV_TO_PYTORCH3D.T
    out[missing] = np.nan
    return out.astype(np.float32)


def pose_matrix(rotation_wxyz: np.ndarray, translation: np.ndarray, scale: float | np.ndarray) -> np.ndarray:
    """(4, 4) similarity p_cam = s · R(q) · p_local + t (PyTorch3D camera axes). ``scale`` must be uniform."""
    q = np.asarray(rotation_wxyz, dtype=np.float64).reshape(-1)
    if q.shape != (4,) or not np.isfinite(q).all() or np.linalg.norm(q) < 1e-9:
        raise InvalidInputError("rotation", f"expected a non-zero quaternion (w, x, y, z), got {q}")
    s = np.asarray(scale, dtype=np.float64).reshape(-1)
    if not np.allclose(s, s[0], rtol=1e-4) or not np.isfinite(s).all() or s[0] <= 0:
        raise InvalidInputError("scale", f"expected one positive uniform scale, got {s}")
    t = np.asarray(translation, dtype=np.float64).reshape(-1)
    if t.shape != (3,) or not np.isfinite(t).all():
        raise InvalidInputError("translation", f"expected 3 finite values, got {t}")
    R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()  # scipy wants (x, y, z, w)
    T = np.eye(4)
    T[:3, :3] = s[0] * R
    T[:3, 3] = t
    return T


def local_to_opencv_camera(
    vertices_local: np.ndarray,
    rotation_wxyz: np.ndarray,
    translation: np.ndarray,
    scale: float | np.ndarray,
    from_glb: bool = False,
) -> np.ndarray:
    """SAM 3D mesh vertices (local frame; y-up GLB when ``from_glb``) → OpenCV camera frame, metres."""
    v = np.asarray(vertices_local, dtype=np.float64)
    if from_glb:
        v = v @ GLB_Y_UP_FROM_Z_UP  # row vectors: v · M = (Mᵀ v)ᵀ = (M⁻¹ v)ᵀ, undoing the export rotation
    T = pose_matrix(rotation_wxyz, translation, scale)
    p3d = v @ T[:3, :3].T + T[:3, 3]
    return p3d @ OPENCV_TO_PYTORCH3D.T


class Sam3DReconstructor:
    """Runs SAM 3D Objects from a local config; import-guarded (the package exists only on GPU servers)."""

    name = "sam3d"
    serves_images = True

    @classmethod
    def from_settings(cls, cfg) -> Sam3DReconstructor:
        if cfg.sam3d_config is None:
            raise InvalidInputError("RECONSTRUCTOR_SAM3D_CONFIG", "the sam3d backend needs its config path")
        return cls(str(cfg.sam3d_config))

    def for_observation(self, obs) -> Sam3DReconstructor:
        return self

    def __init__(self, config_path: str, compile: bool = False) -> None:
        try:
            from sam3d_objects.inference import Inference  # type: ignore[import-not-found]
        except ImportError as exc:  # pragma: no cover - GPU servers only
            raise ImportError(
                "the sam3d backend needs Meta's SAM 3D Objects on a CUDA machine: "
                "git clone https://github.com/facebookresearch/sam-3d-objects && pip install -e sam-3d-objects "
                "(see README, 'Real models on a GPU server')"
            ) from exc
        self._inference = Inference(config_path, compile=compile)  # pragma: no cover

    def reconstruct(
        self, rgb: np.ndarray, point_map: np.ndarray, mask: np.ndarray, intrinsics: Intrinsics, seed: int = 0
    ) -> Reconstruction:  # pragma: no cover - needs the GPU model
        out = self._inference(
            np.asarray(rgb), np.asarray(mask, bool), seed=int(seed), pointmap=to_pytorch3d_pointmap(point_map)
        )
        mesh = out["mesh"]
        verts = np.asarray(mesh.vertices if hasattr(mesh, "vertices") else mesh["vertices"], dtype=np.float64)
        faces = np.asarray(mesh.faces if hasattr(mesh, "faces") else mesh["faces"], dtype=np.int64)
        v_cam = local_to_opencv_camera(
            verts, np.asarray(out["rotation"]), np.asarray(out["translation"]), np.asarray(out["scale"])
        )
        return Reconstruction(v_cam, faces, self.name, {"oracle": False, "seed": int(seed)})
