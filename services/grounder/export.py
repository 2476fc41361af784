"""Client-facing files: regions as binary PLY point clouds with normals, meshes as PLY and GLB (trimesh)."""

from __future__ import annotations

import numpy as np
import trimesh


def points_ply(points: np.ndarray, normals: np.ndarray | None = None) -> bytes:
    """(N, 3) points (and normals) → binary little-endian PLY with float32 x y z [nx ny nz]."""
    p = np.asarray(points, dtype="<f4").reshape(-1, 3)
    cols = ["x", "y", "z"]
    data = p
    if normals is not None:
        data = np.hstack([p, np.asarray(normals, dtype="<f4").reshape(-1, 3)])
        cols += ["nx", "ny", "nz"]
    header = "ply\nformat binary_little_endian 1.0\ncomment grow2 region (metres)\n"
    header += f"element vertex {len(p)}\n" + "".join(f"property float {c}\n" for c in cols) + "end_header\n"
    return header.encode() + np.ascontiguousarray(data, dtype="<f4").tobytes()


# glTF is y-up: the base frame's z (up) becomes glTF's y; the camera frame's −y (up in the image) does.
GLTF_FROM_BASE = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])
GLTF_FROM_CAMERA = np.diag([1.0, -1.0, -1.0, 1.0])


def mesh_files(vertices: np.ndarray, faces: np.ndarray, frame: str = "camera") -> dict[str, bytes]:
    """{"ply": bytes, "glb": bytes} of a triangle mesh in ``frame`` (``camera`` or ``base``), metres. The PLY
    keeps the frame's axes; the GLB is turned to glTF's y-up (``GLTF_FROM_BASE`` / ``GLTF_FROM_CAMERA``) so
    standard viewers show it upright."""
    v = np.asarray(vertices, dtype=np.float64)
    m = trimesh.Trimesh(v, np.asarray(faces), process=False)
    G = GLTF_FROM_BASE if frame == "base" else GLTF_FROM_CAMERA
    g = trimesh.Trimesh(v @ G[:3, :3].T, np.asarray(faces), process=False)
    return {"ply": m.export(file_type="ply"), "glb": g.export(file_type="glb")}
