"""Virtual views around a registered mesh (paper: K = 8).

The views sit on a sphere around the mesh's bounding-sphere centre, in the mesh's own frame (the
observing camera's frame for a registered mesh). ``up`` is the world up expressed in that frame
(camera frame: R_world_cameraᵀ·[0, 0, 1]; without a camera pose, −y of the camera is used).

Default layout (K = 8): azimuths 0°, 45°, …, 315° about ``up``; elevations alternating +35.26° and
−35.26° (an antiprism close to the cube's corners), so every face of a convex object is seen by at
least one view — including the underside, which the real observation never shows. Distance: the
bounding sphere fills ``1/margin`` of the narrower field of view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.common.camera import Intrinsics, look_at
from services.common.errors import InvalidInputError
from services.common.render import RaycastRenderer, RenderMesh, RenderResult
from services.grounder.config import ViewSettings


def view_poses(
    center: np.ndarray, radius: float, up: np.ndarray | None = None, cfg: ViewSettings | None = None
) -> list[np.ndarray]:
    """``cfg.n_views`` poses T_frame_camera looking at ``center`` (m) from around a sphere of ``radius``."""
    cfg = cfg or ViewSettings()
    if cfg.n_views < 1:
        raise InvalidInputError("n_views", f"must be >= 1, got {cfg.n_views}")
    if not np.isfinite(radius) or radius <= 0:
        raise InvalidInputError("radius", f"must be a positive finite size, got {radius}")
    up = np.array([0.0, -1.0, 0.0]) if up is None else np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    # An orthonormal frame (e1, e2, up) for azimuths.
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(up, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    K = cfg.intrinsics()
    half = min(math.atan(K.width / (2 * K.fx)), math.atan(K.height / (2 * K.fy)))
    dist = radius * cfg.margin / math.sin(half)
    poses = []
    for k in range(cfg.n_views):
        az = math.radians(cfg.azimuth_offset_deg) + 2 * math.pi * k / cfg.n_views
        el = math.radians(cfg.elevation_deg) * (1 if k % 2 == 0 else -1)
        direction = math.cos(el) * (math.cos(az) * e1 + math.sin(az) * e2) + math.sin(el) * up
        poses.append(look_at(center + dist * direction, center, up=up))
    return poses


@dataclass
class MultiView:
    """K rendered views of one mesh: ``renderer`` (its faces index ``result.triangle``), ``result``,
    ``poses`` (T_frame_camera), ``intrinsics``."""

    renderer: RaycastRenderer
    result: RenderResult
    poses: list[np.ndarray]
    intrinsics: Intrinsics


def render_views(
    vertices: np.ndarray,
    faces: np.ndarray,
    up: np.ndarray | None = None,
    cfg: ViewSettings | None = None,
    vertex_colors: np.ndarray | None = None,
    face_part: np.ndarray | None = None,
) -> MultiView:
    """Render ``cfg.n_views`` views around the mesh (vertices (V, 3) m, any frame; faces (F, 3)).

    ``face_part`` (F,) optional labels, rendered into ``result.part`` as label + 1 (0 = background).
    """
    cfg = cfg or ViewSettings()
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if faces.ndim != 2 or len(faces) == 0:
        raise InvalidInputError("mesh.faces", "mesh has no faces")
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    center, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
    fp = None if face_part is None else np.asarray(face_part) + 1
    r = RaycastRenderer([RenderMesh(vertices, faces, 1, vertex_colors, fp)], background=(255, 255, 255))
    poses = view_poses(center, radius, up, cfg)
    K = cfg.intrinsics()
    return MultiView(r, r.render(K, poses), poses, K)
