"""CPU RGB-D renderer on open3d's ``RaycastingScene`` (Embree).

One scene holds any number of triangle meshes; :meth:`RaycastRenderer.render` casts all pixels of
several pinhole views in one batched call and returns per-pixel z-depth, the hit triangle, its
barycentric coordinates, the camera-frame normal, instance and part ids and a shaded colour.

Frames: mesh vertices are in the world frame; every view is given by its :class:`Intrinsics` and
``T_world_camera`` (OpenCV axes). Pixel (u, v) is cast through K⁻¹ [u, v, 1] (see ``camera.py``), with a
ray direction whose camera z component is 1, so the ray parameter of a hit is its z-depth in metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from services.common.camera import Intrinsics, pixel_rays, validate_pose
from services.common.errors import InvalidInputError

try:  # open3d is the `render` extra; fail with the exact install command, not a bare ImportError.
    import open3d as o3d
except ImportError as exc:  # pragma: no cover - exercised only on installs without the extra
    raise ImportError("the CPU renderer needs open3d: pip install 'grow2[render]'") from exc

MISS = -1
_INVALID = np.uint32(o3d.t.geometry.RaycastingScene.INVALID_ID)


@dataclass
class RenderMesh:
    """One mesh to render. Shapes: vertices (V, 3) m in world; faces (F, 3) int; vertex_colors (V, 3)
    in [0, 1]; face_part (F,) int part ids (0 = unlabelled); ``instance_id`` > 0 (0 is background)."""

    vertices: np.ndarray
    faces: np.ndarray
    instance_id: int
    vertex_colors: np.ndarray | None = None
    face_part: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or not np.all(np.isfinite(self.vertices)):
            raise InvalidInputError("vertices", f"expected finite (V, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise InvalidInputError("faces", f"expected non-empty (F, 3), got {self.faces.shape}")
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            raise InvalidInputError("faces", "vertex index out of range")
        if self.vertex_colors is None:
            self.vertex_colors = np.full((len(self.vertices), 3), 0.7)
        self.vertex_colors = np.asarray(self.vertex_colors, dtype=np.float64)
        if self.vertex_colors.shape != self.vertices.shape:
            raise InvalidInputError("vertex_colors", f"expected {self.vertices.shape}")
        if self.face_part is None:
            self.face_part = np.zeros(len(self.faces), dtype=np.int64)
        self.face_part = np.asarray(self.face_part, dtype=np.int64)
        if self.face_part.shape != (len(self.faces),):
            raise InvalidInputError("face_part", f"expected ({len(self.faces)},)")


@dataclass
class RenderResult:
    """Per-view, per-pixel outputs; N views of H×W pixels.

    depth (N, H, W) float32 z-depth in m, 0 where nothing was hit; triangle (N, H, W) int64 index into
    the renderer's concatenated faces, −1 on a miss; bary (N, H, W, 2) float32 barycentric (u, v) of
    the hit (point = (1−u−v)·v0 + u·v1 + v·v2); normal (N, H, W, 3) float32 unit face normal in the
    camera frame, flipped towards the camera; instance / part (N, H, W) int32 (0 = none); rgb
    (N, H, W, 3) uint8 shaded colour. ``points_world`` gives the exact hit positions.
    """

    depth: np.ndarray
    triangle: np.ndarray
    bary: np.ndarray
    normal: np.ndarray
    instance: np.ndarray
    part: np.ndarray
    rgb: np.ndarray
    origins: np.ndarray = field(repr=False)  # (N, 3) camera centres, world
    directions: np.ndarray = field(repr=False)  # (N, H, W, 3) world ray directions (camera z = 1)

    @property
    def hit(self) -> np.ndarray:
        """(N, H, W) bool: the pixel's ray hit a mesh."""
        return self.triangle >= 0

    def points_world(self) -> np.ndarray:
        """(N, H, W, 3) float64 hit points in world (origin + t·dir), NaN on a miss."""
        pts = self.origins[:, None, None, :] + self.directions * self.depth[..., None]
        return np.where(self.hit[..., None], pts, np.nan)


class RaycastRenderer:
    """A static set of meshes, rendered from any number of pinhole views."""

    def __init__(
        self,
        meshes: Sequence[RenderMesh],
        background: tuple[int, int, int] = (214, 220, 228),
        ambient: float = 0.35,
        light_dir_world: tuple[float, float, float] = (0.3, -0.4, 1.0),
    ) -> None:
        if not meshes:
            raise InvalidInputError("meshes", "nothing to render")
        offs = np.cumsum([0] + [len(m.vertices) for m in meshes])
        self.vertices = np.concatenate([m.vertices for m in meshes])
        self.faces = np.concatenate([m.faces + o for m, o in zip(meshes, offs[:-1], strict=True)])
        self.vertex_colors = np.concatenate([m.vertex_colors for m in meshes])
        self.face_instance = np.concatenate(
            [np.full(len(m.faces), m.instance_id, dtype=np.int32) for m in meshes]
        )
        self.face_part = np.concatenate([m.face_part for m in meshes]).astype(np.int32)
        v = self.vertices[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        self.face_normals = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-18)
        self.background = np.asarray(background, dtype=np.uint8)
        self.ambient = float(ambient)
        light = np.asarray(light_dir_world, dtype=np.float64)
        self.light_world = light / np.linalg.norm(light)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(self.vertices.astype(np.float32)),
            o3d.core.Tensor(self.faces.astype(np.uint32)),
        )

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def render(
        self, intrinsics: Intrinsics, T_world_cameras: Sequence[np.ndarray] | np.ndarray
    ) -> RenderResult:
        """Render N views sharing ``intrinsics``; ``T_world_cameras`` is (N, 4, 4) or a list of (4, 4)."""
        poses = [validate_pose(T, f"T_world_camera[{i}]") for i, T in enumerate(T_world_cameras)]
        if not poses:
            raise InvalidInputError("T_world_camera", "no views requested")
        N, H, W = len(poses), intrinsics.height, intrinsics.width
        d_cam = pixel_rays(intrinsics).astype(np.float32).reshape(-1, 3)  # (HW, 3), z = 1
        R = np.stack([T[:3, :3] for T in poses]).astype(np.float32)  # (N, 3, 3)
        origins = np.stack([T[:3, 3] for T in poses])  # (N, 3)
        rays = np.empty((N, H * W, 6), dtype=np.float32)
        rays[..., :3] = origins[:, None, :]
        np.matmul(d_cam[None], R.transpose(0, 2, 1), out=rays[..., 3:])
        out = self._scene.cast_rays(o3d.core.Tensor(rays))

        prim = out["primitive_ids"].numpy()  # (N, HW) uint32
        t_hit = out["t_hit"].numpy()
        uvs = out["primitive_uvs"].numpy()
        depth = np.zeros((N, H * W), dtype=np.float32)
        tri = np.full((N, H * W), MISS, dtype=np.int64)
        bary = np.zeros((N, H * W, 2), dtype=np.float32)
        normal = np.zeros((N, H * W, 3), dtype=np.float32)
        instance = np.zeros((N, H * W), dtype=np.int32)
        part = np.zeros((N, H * W), dtype=np.int32)
        rgb = np.empty((N, H * W, 3), dtype=np.uint8)
        rgb[:] = self.background
        for i in range(N):
            hit = np.flatnonzero(prim[i] != _INVALID)
            idx = prim[i, hit].astype(np.int64)
            tri[i, hit] = idx
            depth[i, hit] = t_hit[i, hit]
            uv = uvs[i, hit]
            bary[i, hit] = uv
            instance[i, hit] = self.face_instance[idx]
            part[i, hit] = self.face_part[idx]
            # Camera-frame normal (R^T n), flipped to face the camera: thin open shells show both sides.
            n_cam = self.face_normals[idx].astype(np.float32) @ R[i]
            d = d_cam[hit]
            dn = np.einsum("ij,ij->i", n_cam, d)
            n_cam[dn > 0] *= -1.0
            normal[i, hit] = n_cam
            # Colour: barycentric interpolation of vertex colours; Lambert (world light) + headlight.
            fv = self.faces[idx]
            u, v = uv[:, 0:1], uv[:, 1:2]
            base = (1 - u - v) * self.vertex_colors[fv[:, 0]]
            base += u * self.vertex_colors[fv[:, 1]] + v * self.vertex_colors[fv[:, 2]]
            lam = np.clip(n_cam @ (self.light_world.astype(np.float32) @ R[i]), 0.0, 1.0)
            head = np.abs(dn) / np.linalg.norm(d, axis=1)
            shade = self.ambient + (1 - self.ambient) * (0.6 * lam + 0.4 * head)
            rgb[i, hit] = np.clip(base * shade[:, None] * 255.0 + 0.5, 0, 255).astype(np.uint8)
        d_world = rays[..., 3:].reshape(N, H, W, 3)
        depth, tri, bary, normal = (a.reshape(N, H, W, *a.shape[2:]) for a in (depth, tri, bary, normal))
        instance, part, rgb = (a.reshape(N, H, W, *a.shape[2:]) for a in (instance, part, rgb))
        return RenderResult(depth, tri, bary, normal, instance, part, rgb, origins, d_world)
