"""The grounding stage as plain functions: render K views of a mesh, fuse part masks into a Region, the
single-view ablation, and oracle / corrupted masks for synthetic scenes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from services.common.camera import Intrinsics
from services.common.errors import InvalidInputError
from services.common.render import RaycastRenderer, RenderMesh, RenderResult
from services.grounder.fusion import FusionConfig, fuse_points
from services.grounder.pointmap import check_mask
from services.grounder.region import Region
from services.grounder.views import ViewConfig, view_poses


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
    cfg: ViewConfig | None = None,
    vertex_colors: np.ndarray | None = None,
    face_part: np.ndarray | None = None,
) -> MultiView:
    """Render ``cfg.n_views`` views around the mesh (vertices (V, 3) m, any frame; faces (F, 3)).

    ``face_part`` (F,) optional labels, rendered into ``result.part`` as label + 1 (0 = background).
    """
    cfg = cfg or ViewConfig()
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


def oracle_view_masks(mv: MultiView, part_index: int) -> np.ndarray:
    """(K, H, W) masks of one part from views rendered with ``face_part`` (the scene kit's labels)."""
    return mv.result.part == part_index + 1


def corrupt_masks(
    masks: np.ndarray,
    rng: np.random.Generator,
    max_morph_px: int = 3,
    blobs_per_view: int = 2,
    blob_radius_px: tuple[int, int] = (6, 18),
    drop_views: int = 1,
    support: np.ndarray | None = None,
) -> np.ndarray:
    """Segmenter-like noise: per view random erosion/dilation, false-positive blobs (inside ``support``,
    e.g. the object's silhouette), and ``drop_views`` views with an empty mask."""
    out = np.array(masks, dtype=bool)
    K, H, W = out.shape
    yy, xx = np.mgrid[:H, :W]
    for k in range(K):
        px = int(rng.integers(-max_morph_px, max_morph_px + 1))
        if px > 0:
            out[k] = ndimage.binary_dilation(out[k], iterations=px)
        elif px < 0:
            out[k] = ndimage.binary_erosion(out[k], iterations=-px)
        allowed = support[k] if support is not None else np.ones((H, W), bool)
        cand = np.argwhere(allowed)
        for _ in range(blobs_per_view if len(cand) else 0):
            cy, cx = cand[rng.integers(len(cand))]
            r = rng.integers(*blob_radius_px)
            out[k] |= ((yy - cy) ** 2 + (xx - cx) ** 2 <= r * r) & allowed
    for k in rng.choice(K, size=min(drop_views, K), replace=False):
        out[k] = False
    return out


def point_normals(points: np.ndarray) -> np.ndarray:
    """(H, W, 3) camera-frame point map → (H, W, 3) unit normals facing the camera (NaN where undefined),
    from central differences of neighbouring pixels."""
    dx = np.full_like(points, np.nan)
    dy = np.full_like(points, np.nan)
    dx[:, 1:-1] = points[:, 2:] - points[:, :-2]
    dy[1:-1] = points[2:] - points[:-2]
    n = np.cross(dx, dy)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    flip = np.einsum("hwi,hwi->hw", n, points) > 0
    n[flip] *= -1
    return n


def single_view_region(
    point_map: np.ndarray,
    mask: np.ndarray,
    intrinsics: Intrinsics,
    object_diag: float,
    cfg: FusionConfig | None = None,
) -> Region:
    """The "w/o multi-view" ablation: the part mask of the observation, back-projected through the observed
    depth (point_map (H, W, 3), camera frame), then DBSCAN. Area from the pixels' surface footprints."""
    m = check_mask(mask, point_map.shape[:2])
    n = point_normals(point_map)
    z = point_map[..., 2]
    ray = point_map / np.linalg.norm(point_map, axis=-1, keepdims=True)
    cos = np.abs(np.einsum("hwi,hwi->hw", n, ray))
    footprint = z**2 / (intrinsics.fx * intrinsics.fy) / np.maximum(cos, 0.2)
    pts, nrm, area = point_map[m], n[m], footprint[m]
    nrm = np.where(np.isfinite(nrm), nrm, np.array([0.0, 0.0, -1.0]))
    return fuse_points(pts, nrm, object_diag, np.nan_to_num(area), cfg)
