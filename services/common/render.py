"""CPU RGB-D renderer on open3d's ``RaycastingScene`` (Embree).

One scene holds any number of triangle meshes; :meth:`RaycastRenderer.render` casts all pixels of
several pinhole views in one batched call and returns per-pixel z-depth, the hit triangle, its
barycentric coordinates, instance and part ids, and — computed on first access, since the grounder's
geometry path does not need them — camera-frame normals and a shaded colour image.

Frames: mesh vertices are in the world frame; every view is given by its :class:`Intrinsics` and
``T_world_camera`` (OpenCV axes). Pixel (u, v) is cast through K⁻¹ [u, v, 1] (see ``camera.py``), with a
ray direction whose camera z component is 1, so the ray parameter of a hit is its z-depth in metres.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np

from services.common.camera import Intrinsics, invert, pixel_rays, validate_pose
from services.common.errors import InvalidInputError

try:  # open3d is the `render` extra; fail with the exact install command, not a bare ImportError.
    import open3d as o3d
except ImportError as exc:  # pragma: no cover - exercised only on installs without the extra
    raise ImportError("the CPU renderer needs open3d: pip install 'grow2[render]'") from exc

MISS = -1
_POOL = ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1)), thread_name_prefix="render")


class RenderMesh:
    """One mesh to render. Shapes: vertices (V, 3) m in world; faces (F, 3) int; vertex_colors (V, 3)
    in [0, 1]; face_part (F,) int part ids (0 = unlabelled); ``instance_id`` ≥ 0 (0 = background)."""

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        instance_id: int,
        vertex_colors: np.ndarray | None = None,
        face_part: np.ndarray | None = None,
    ) -> None:
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.instance_id = int(instance_id)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or not np.all(np.isfinite(self.vertices)):
            raise InvalidInputError("vertices", f"expected finite (V, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise InvalidInputError("faces", f"expected non-empty (F, 3), got {self.faces.shape}")
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            raise InvalidInputError("faces", "vertex index out of range")
        vc = np.full((len(self.vertices), 3), 0.7) if vertex_colors is None else vertex_colors
        self.vertex_colors = np.asarray(vc, dtype=np.float64)
        if self.vertex_colors.shape != self.vertices.shape:
            raise InvalidInputError("vertex_colors", f"expected {self.vertices.shape}")
        fp = np.zeros(len(self.faces), dtype=np.int64) if face_part is None else face_part
        self.face_part = np.asarray(fp, dtype=np.int64)
        if self.face_part.shape != (len(self.faces),):
            raise InvalidInputError("face_part", f"expected ({len(self.faces)},)")


class RenderResult:
    """Per-view, per-pixel outputs of N views of H×W pixels.

    depth (N, H, W) float32 z-depth in m, 0 where nothing was hit; triangle (N, H, W) int32 index into
    the renderer's concatenated faces, −1 on a miss; bary (N, H, W, 2) float32 barycentric (u, v) of
    the hit (point = (1−u−v)·v0 + u·v1 + v·v2); instance / part (N, H, W) int32 (0 = none). On first
    access: normal (N, H, W, 3) float32 unit face normal in the camera frame, flipped towards the
    camera; rgb (N, H, W, 3) uint8 shaded colour. ``points_world`` gives the exact hit positions.
    """

    def __init__(
        self,
        renderer: RaycastRenderer,
        intrinsics: Intrinsics,
        poses: list[np.ndarray],
        depth: np.ndarray,
        triangle: np.ndarray,
        bary: np.ndarray,
    ) -> None:
        self._renderer, self._intrinsics, self._poses = renderer, intrinsics, poses
        self.depth, self.triangle, self.bary = depth, triangle, bary
        self._normal: np.ndarray | None = None
        self._rgb: np.ndarray | None = None
        self._instance: np.ndarray | None = None
        self._part: np.ndarray | None = None

    @property
    def instance(self) -> np.ndarray:
        """(N, H, W) int32 instance ids (0 = none), gathered on first access."""
        if self._instance is None:
            self._instance = self._renderer._face_instance_bg[self.triangle]
        return self._instance

    @property
    def part(self) -> np.ndarray:
        """(N, H, W) int32 part ids (0 = none), gathered on first access."""
        if self._part is None:
            self._part = self._renderer._face_part_bg[self.triangle]
        return self._part

    @property
    def hit(self) -> np.ndarray:
        """(N, H, W) bool: the pixel's ray hit a mesh."""
        return self.triangle >= 0

    @property
    def origins(self) -> np.ndarray:
        """(N, 3) camera centres in world."""
        return np.stack([T[:3, 3] for T in self._poses])

    @property
    def normal(self) -> np.ndarray:
        if self._normal is None:
            self._shade()
        return self._normal

    @property
    def rgb(self) -> np.ndarray:
        if self._rgb is None:
            self._shade()
        return self._rgb

    def directions(self) -> np.ndarray:
        """(N, H, W, 3) float64 world ray directions (camera z component = 1)."""
        d = pixel_rays(self._intrinsics)
        return np.stack([d @ T[:3, :3].T for T in self._poses])

    def points_world(self) -> np.ndarray:
        """(N, H, W, 3) float64 hit points in world (origin + t·dir), NaN on a miss."""
        pts = self.origins[:, None, None, :] + self.directions() * self.depth[..., None]
        return np.where(self.hit[..., None], pts, np.nan)

    def _shade(self) -> None:
        r, N = self._renderer, len(self._poses)
        H, W = self.depth.shape[1:]
        tri = self.triangle.reshape(N, H * W)
        bary = self.bary.reshape(N, H * W, 2)
        rays_cam = _camera_rays(self._intrinsics)
        R = np.stack([T[:3, :3] for T in self._poses]).astype(np.float32)
        normal = np.zeros((N, H * W, 3), dtype=np.float32)
        rgb = np.empty((N, H * W, 3), dtype=np.uint8)
        bg = _background(r.background, H * W)
        light = r.light_world.astype(np.float32)

        def shade_view(i: int) -> None:
            np.copyto(rgb[i], bg)
            hit = np.flatnonzero(tri[i] >= 0)
            idx = tri[i, hit]
            # Camera-frame normal (R^T n), flipped to face the camera: thin open shells show both sides.
            n_cam = r.face_normals32[idx] @ R[i]
            d = rays_cam[hit]
            dn = np.einsum("ij,ij->i", n_cam, d)
            n_cam *= np.where(dn > 0, -1.0, 1.0).astype(np.float32)[:, None]
            normal[i, hit] = n_cam
            # Colour: barycentric interpolation of vertex colours; Lambert (world light) + headlight.
            uv = bary[i, hit]
            w = np.empty((len(hit), 3), dtype=np.float32)
            w[:, 1:] = uv
            w[:, 0] = 1.0 - uv[:, 0] - uv[:, 1]
            base = np.einsum("ki,kic->kc", w, r.colors32[r.faces[idx]])
            lam = np.clip(n_cam @ (light @ R[i]), 0.0, 1.0)
            head = np.abs(dn) / np.linalg.norm(d, axis=1)
            shade = (r.ambient * 255.0) + ((1 - r.ambient) * 255.0) * (0.6 * lam + 0.4 * head)
            rgb[i, hit] = np.clip(base * shade[:, None] + 0.5, 0, 255).astype(np.uint8)

        list(_POOL.map(shade_view, range(N)))  # numpy releases the GIL here: views shade in parallel
        self._normal = normal.reshape(N, H, W, 3)
        self._rgb = rgb.reshape(N, H, W, 3)


@lru_cache(maxsize=8)
def _camera_rays(intrinsics: Intrinsics) -> np.ndarray:
    """(H·W, 3) float32 camera-frame ray directions with z = 1 (read-only, cached per intrinsics)."""
    d = pixel_rays(intrinsics).astype(np.float32).reshape(-1, 3)
    d.flags.writeable = False
    return d


@lru_cache(maxsize=8)
def _background_cached(color: tuple[int, int, int], n: int) -> np.ndarray:
    bg = np.empty((n, 3), dtype=np.uint8)
    bg[:] = color
    bg.flags.writeable = False
    return bg


def _background(color: np.ndarray, n: int) -> np.ndarray:
    return _background_cached(tuple(int(c) for c in color), n)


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
        self.face_instance = np.concatenate([np.full(len(m.faces), m.instance_id, np.int32) for m in meshes])
        self.face_part = np.concatenate([m.face_part for m in meshes]).astype(np.int32)
        # Lookup tables ending with the background entry: index −1 (a miss) maps to 0 without a scatter.
        self._face_instance_bg = np.append(self.face_instance, np.int32(0))
        self._face_part_bg = np.append(self.face_part, np.int32(0))
        v = self.vertices[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        self.face_areas = 0.5 * norm[:, 0]  # (F,) m²
        self.face_normals = n / np.maximum(norm, 1e-18)
        self.face_normals32 = self.face_normals.astype(np.float32)
        self.colors32 = self.vertex_colors.astype(np.float32)
        self.background = np.asarray(background, dtype=np.uint8)
        self.ambient = float(ambient)
        light = np.asarray(light_dir_world, dtype=np.float64)
        self.light_world = light / np.linalg.norm(light)
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        self._corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(self.vertices.astype(np.float32)),
            o3d.core.Tensor(self.faces.astype(np.uint32)),
        )

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def _roi(self, intrinsics: Intrinsics, T_world_camera: np.ndarray) -> tuple[int, int, int, int]:
        """Pixel box (x0, y0, x1, y1), x1/y1 exclusive, containing the projection of every vertex (so of every
        triangle); the whole image when part of the meshes' bounding box lies behind the camera's plane."""
        W, H = intrinsics.width, intrinsics.height
        R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
        if ((self._corners - t) @ R[:, 2]).min() <= 1e-6:  # some geometry at or behind the camera plane
            return 0, 0, W, H
        cam = (self.vertices - t) @ R  # R^T (p − t): the exact projected extent of every vertex
        z = cam[:, 2]
        u = intrinsics.fx * cam[:, 0] / z + intrinsics.cx
        v = intrinsics.fy * cam[:, 1] / z + intrinsics.cy
        x0, x1 = int(np.clip(np.floor(u.min()) - 1, 0, W)), int(np.clip(np.ceil(u.max()) + 2, 0, W))
        y0, y1 = int(np.clip(np.floor(v.min()) - 1, 0, H)), int(np.clip(np.ceil(v.max()) + 2, 0, H))
        return x0, y0, x1, y1

    def render(
        self, intrinsics: Intrinsics, T_world_cameras: Sequence[np.ndarray] | np.ndarray
    ) -> RenderResult:
        """Render N views sharing ``intrinsics``; ``T_world_cameras`` is (N, 4, 4) or a list of (4, 4)."""
        poses = [validate_pose(T, f"T_world_camera[{i}]") for i, T in enumerate(T_world_cameras)]
        if not poses:
            raise InvalidInputError("T_world_camera", "no views requested")
        N, H, W = len(poses), intrinsics.height, intrinsics.width
        # Only pixels inside the projected bounding box of the meshes can hit: cast those (per view), one
        # batch for all views. open3d generates pinhole rays in C++ with pixel centres at u + 0.5, so the
        # principal point is shifted by half a pixel (pixel (u, v) → K⁻¹ [u, v, 1], z = 1, as camera.py).
        rois = [self._roi(intrinsics, T) for T in poses]
        chunks, spans = [], []
        for T, (x0, y0, x1, y1) in zip(poses, rois, strict=True):
            if x1 <= x0 or y1 <= y0:
                spans.append(0)
                continue
            K = intrinsics.K.copy()
            K[0, 2] += 0.5 - x0
            K[1, 2] += 0.5 - y0
            r = self._scene.create_rays_pinhole(
                o3d.core.Tensor(K), o3d.core.Tensor(invert(T)), x1 - x0, y1 - y0
            )
            chunks.append(r.numpy().reshape(-1, 6))
            spans.append(len(chunks[-1]))
        depth = np.zeros((N, H, W), dtype=np.float32)
        tri = np.full((N, H, W), MISS, dtype=np.int32)
        bary = np.zeros((N, H, W, 2), dtype=np.float32)
        if chunks:
            rays = np.concatenate(chunks) if len(chunks) > 1 else chunks[0]
            out = self._scene.cast_rays(o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays)))
            prim = out["primitive_ids"].numpy().view(np.int32)  # INVALID_ID (2³²−1) reads as −1 = MISS
            t_hit = out["t_hit"].numpy()
            uvs = out["primitive_uvs"].numpy()
            off = 0
            for i, ((x0, y0, x1, y1), n) in enumerate(zip(rois, spans, strict=True)):
                if n == 0:
                    continue
                h, w = y1 - y0, x1 - x0
                sl = slice(off, off + n)
                tri[i, y0:y1, x0:x1] = prim[sl].reshape(h, w)
                depth[i, y0:y1, x0:x1] = np.where(prim[sl] >= 0, t_hit[sl], 0.0).reshape(h, w)
                bary[i, y0:y1, x0:x1] = uvs[sl].reshape(h, w, 2)
                off += n
        return RenderResult(self, intrinsics, poses, depth, tri, bary)
