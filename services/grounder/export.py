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


def mesh_files(vertices: np.ndarray, faces: np.ndarray) -> dict[str, bytes]:
    """{"ply": bytes, "glb": bytes} of a triangle mesh (metres, the frame it is given in)."""
    m = trimesh.Trimesh(np.asarray(vertices), np.asarray(faces), process=False)
    return {"ply": m.export(file_type="ply"), "glb": m.export(file_type="glb")}
