"""Geometry every service shares: depth → point maps and normals, masked RGB-D crops, camera → world,
oriented bounding boxes and area-uniform surface sampling.

Depth comes as uint16 millimetres or float32/float64 metres; 0 or NaN marks a missing pixel. Point maps are
(H, W, 3) float64 in the camera frame (OpenCV axes: x right, y down, z forward), NaN where depth is missing.
Needs scipy and trimesh (the ``geometry`` extra); the gateway and the client never import it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from services.common.camera import Intrinsics, depth_to_points, transform_points, validate_pose
from services.common.errors import InvalidInputError


def depth_to_meters(depth: np.ndarray) -> np.ndarray:
    """(H, W) depth → float64 metres with NaN for missing; uint16 is millimetres, floats are metres."""
    d = np.asarray(depth)
    if d.ndim != 2:
        raise InvalidInputError("depth", f"expected a 2-D image, got shape {d.shape}")
    if d.dtype == np.uint16:
        m = d.astype(np.float64) / 1000.0
    elif np.issubdtype(d.dtype, np.floating):
        m = d.astype(np.float64)
    else:
        raise InvalidInputError("depth", f"expected uint16 millimetres or float metres, got {d.dtype}")
    return np.where(np.isfinite(m) & (m > 0), m, np.nan)


def point_map(depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(H, W) depth → (H, W, 3) camera-frame points in metres, NaN where missing."""
    return depth_to_points(depth_to_meters(depth), intrinsics)


def check_mask(mask: np.ndarray, shape: tuple[int, int], field: str = "mask") -> np.ndarray:
    """Validate an (H, W) mask against an image shape and return it as bool; it must not be empty."""
    m = np.asarray(mask)
    if m.shape != tuple(shape):
        raise InvalidInputError(field, f"shape {m.shape} does not match the image {tuple(shape)}")
    m = m.astype(bool)
    if not m.any():
        raise InvalidInputError(field, "is empty (no pixel set)")
    return m


@dataclass
class Crop:
    """A masked RGB-D crop of one object.

    rgb (h, w, 3) uint8, depth (h, w) float64 m (NaN outside the mask or missing), mask (h, w) bool,
    points (h, w, 3) camera-frame m (NaN likewise), ``box`` = (x0, y0, x1, y1) in the full image
    (x1, y1 exclusive) and ``intrinsics`` of the crop (principal point shifted by the box origin).
    """

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    points: np.ndarray
    box: tuple[int, int, int, int]
    intrinsics: Intrinsics

    def valid_points(self) -> np.ndarray:
        """(N, 3) camera-frame points of masked pixels with depth."""
        p = self.points[self.mask]
        return p[np.isfinite(p).all(axis=1)]


def masked_crop(
    rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, intrinsics: Intrinsics, margin: int = 8
) -> Crop:
    """Crop RGB-D to the mask's bounding box (plus ``margin`` px); raise if no masked pixel has depth."""
    rgb = np.asarray(rgb)
    H, W = intrinsics.height, intrinsics.width
    if rgb.shape[:2] != (H, W) or rgb.ndim != 3:
        raise InvalidInputError("rgb", f"shape {rgb.shape} does not match intrinsics {H}x{W}x3")
    d = depth_to_meters(depth)
    if d.shape != (H, W):
        raise InvalidInputError("depth", f"shape {d.shape} does not match intrinsics {H}x{W}")
    m = check_mask(mask, (H, W))
    if not np.isfinite(d[m]).any():
        raise InvalidInputError("depth", "no valid depth inside the mask")
    ys, xs = np.nonzero(m)
    x0, y0 = max(0, xs.min() - margin), max(0, ys.min() - margin)
    x1, y1 = min(W, xs.max() + 1 + margin), min(H, ys.max() + 1 + margin)
    pts = depth_to_points(np.nan_to_num(d, nan=0.0), intrinsics)
    pts[~m] = np.nan
    crop_intr = Intrinsics(
        fx=intrinsics.fx,
        fy=intrinsics.fy,
        cx=intrinsics.cx - x0,
        cy=intrinsics.cy - y0,
        width=x1 - x0,
        height=y1 - y0,
    )
    dc = np.where(m, d, np.nan)
    return Crop(
        rgb[y0:y1, x0:x1].copy(),
        dc[y0:y1, x0:x1],
        m[y0:y1, x0:x1],
        pts[y0:y1, x0:x1],
        (x0, y0, x1, y1),
        crop_intr,
    )


def to_world(points_cam: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame points → world (NaN stays NaN)."""
    return transform_points(validate_pose(T_world_camera, "T_world_camera"), points_cam)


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


@dataclass
class OBB:
    """Oriented bounding box: ``center`` (3,) m, ``rotation`` (3, 3) columns = box axes, ``extents`` (3,) m
    full side lengths, sorted descending (axis 0 longest, axis 2 shortest)."""

    center: np.ndarray
    rotation: np.ndarray
    extents: np.ndarray

    @classmethod
    def from_points(cls, points: np.ndarray) -> OBB:
        """Minimum-volume OBB axes (trimesh: hull faces × 2-D minimum-area rectangles) of the convex hull,
        extents exact over all points; flat or tiny inputs fall back to a PCA box. Deterministic for a given
        point array (the axes of near-symmetric cross-sections are inherently ambiguous)."""
        p = np.asarray(points, dtype=np.float64)
        try:
            if len(p) < 4:
                raise ValueError("too few points")
            h = p[ConvexHull(p).vertices]
            T, _ = trimesh.bounds.oriented_bounds(h)
            R = np.linalg.inv(T)[:3, :3]
        except (ValueError, RuntimeError, QhullError):
            c0 = p.mean(axis=0)
            _, _, vt = np.linalg.svd(p - c0, full_matrices=False)
            R = vt.T
        local = p @ R
        lo, hi = local.min(0), local.max(0)
        c, e = R @ ((lo + hi) / 2), hi - lo
        order = np.argsort(-e, kind="stable")
        R, e = R[:, order], e[order]
        if np.linalg.det(R) < 0:
            R[:, 2] *= -1
        return cls(c, R, e)

    def transformed(self, T: np.ndarray) -> OBB:
        return OBB(transform_points(T, self.center), T[:3, :3] @ self.rotation, self.extents.copy())

    def to_dict(self) -> dict:
        return {
            "center": self.center.tolist(),
            "rotation": self.rotation.tolist(),
            "extents": self.extents.tolist(),
        }


def sample_surface(
    vertices: np.ndarray, faces: np.ndarray, n: int, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform surface samples: (n, 3) points and (n,) face index, deterministic per seed."""
    v = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    rng = np.random.default_rng(seed)
    fi = rng.choice(len(faces), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    return np.einsum("ki,kic->kc", w, v[fi]), fi


def pose_out(T: np.ndarray, frame: str) -> dict:
    """A 4×4 rigid pose as the result reports it: ``frame`` (``base`` or ``camera``: the frame it is
    expressed in), ``matrix`` (row-major 4×4), ``position`` (m) and ``quaternion_xyzw`` (as ROS orders it,
    w ≥ 0)."""
    from scipy.spatial.transform import Rotation

    T = np.asarray(T, dtype=np.float64)
    q = Rotation.from_matrix(T[:3, :3]).as_quat()
    q = -q if q[3] < 0 else q
    return {
        "frame": frame,
        "matrix": T.tolist(),
        "position": T[:3, 3].tolist(),
        "quaternion_xyzw": q.tolist(),
    }


def orient_outward(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int]:
    """``faces`` (F, 3) re-wound so that neighbours agree and each connected piece faces outward (its signed
    volume positive); returns (faces, how many were flipped). An alpha shape's or a hull's triangles come
    in no particular winding (measured: a quarter to all of a reconstructed tool's faces inward), and every
    normal downstream — grasp rays, contact faces, regions — reads it. Winding is propagated over a
    breadth-first spanning tree of the face adjacency (an edge traversed the same way by both faces flips
    one), so a non-manifold edge follows one of its neighbours. ``vertices`` (V, 3)."""
    from collections import deque

    from scipy.sparse import coo_matrix

    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64).copy()
    if len(F) == 0:
        return F, 0
    mesh = trimesh.Trimesh(V, F, process=False)
    adj, edges = mesh.face_adjacency, mesh.face_adjacency_edges
    n = len(F)

    def forward(f: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        rows = F[f]
        iu, iv = np.argmax(rows == u[:, None], axis=1), np.argmax(rows == v[:, None], axis=1)
        return (iu + 1) % 3 == iv

    fl, comp = [False] * n, [-1] * n  # flip, connected piece
    ptr, nbr, odd = [0] * (n + 1), [], []
    if len(adj):
        same = forward(adj[:, 0], edges[:, 0], edges[:, 1]) == forward(adj[:, 1], edges[:, 0], edges[:, 1])
        a, b = np.concatenate([adj[:, 0], adj[:, 1]]), np.concatenate([adj[:, 1], adj[:, 0]])
        w = np.tile(same, 2).astype(np.int8) + 1  # 2: the faces disagree, one must flip (no stored zeros)
        G = coo_matrix((w, (a, b)), shape=(n, n)).tocsr()
        ptr, nbr, odd = G.indptr.tolist(), G.indices.tolist(), (G.data % 2 == 0).tolist()
    pieces = 0
    for start in range(n):  # breadth first over every piece: parents are set before their children
        if comp[start] >= 0:
            continue
        comp[start] = pieces
        queue = deque([start])
        while queue:
            f = queue.popleft()
            for k in range(ptr[f], ptr[f + 1]):
                g = nbr[k]
                if comp[g] < 0:
                    comp[g] = pieces
                    fl[g] = fl[f] ^ odd[k]
                    queue.append(g)
        pieces += 1
    flip, labels = np.asarray(fl, dtype=bool), np.asarray(comp)
    F[flip] = F[flip][:, ::-1]
    # Each connected piece outward: the sign of its volume (about its own centroid).
    tri = V[F]
    for c in range(pieces):
        sel = labels == c
        t = tri[sel] - tri[sel].reshape(-1, 3).mean(axis=0)
        if np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() < 0:
            F[sel] = F[sel][:, ::-1]
            flip[sel] = ~flip[sel]
    return F, int(flip.sum())
