"""Convex collision pieces for scene-kit objects.

Dynamic bodies need convex shapes (a triangle mesh is static-only in PhysX). The object library records the
primitives each object is built from (``PartMesh.pieces``); a primitive that is closed and convex (a box, a
cylinder, a solid of revolution of a convex profile, an ellipsoid) — or within 10 % of its hull's volume —
becomes one convex piece, its hull. The rest (thin walls of vessels, tubes, tori, open bands) are pooled per
object and cut into compact surface patches by k-means on face centroids (cells of about ``cell`` metres),
each patch's hull a piece; a patch of a thin wall spans both of its sides, so a cup's pieces stay a hollow
cup. On the parts the object library marks hollow (where content must pass), a patch whose hull would
reach into open space (one wrapped round a narrow neck: its chord narrows the bore) is split in two until
it does not. A patch too flat for a hull is thickened by ``min_thickness``. Deterministic (seeded k-means),
cached per mesh. A mesh that ends up with no piece is an error, never a massless body.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import trimesh

from services.common.errors import InvalidInputError
from services.simulator.shapes import PartMesh


@dataclass(frozen=True)
class ConvexPiece:
    """One convex collision piece: the part it belongs to (index into ``part_names``) and its hull's
    vertices (n, 3) in the object frame, metres."""

    part: int
    vertices: np.ndarray


def _hull(points: np.ndarray, min_thickness: float) -> np.ndarray | None:
    p = np.unique(np.round(np.asarray(points, dtype=np.float64), 9), axis=0)
    if len(p) < 3:
        return None
    c = p - p.mean(axis=0)
    _, s, vt = np.linalg.svd(c, full_matrices=False)
    if len(s) < 3 or s[2] < 1e-5 * max(s[0], 1e-12) or len(p) < 4:
        n = vt[-1]  # flat: thicken along the normal
        p = np.concatenate([p + n * min_thickness / 2, p - n * min_thickness / 2])
    try:
        h = trimesh.convex.convex_hull(p)
    except Exception:  # qhull failed on a degenerate patch
        return None
    if not np.isfinite(h.volume) or h.volume <= 0:
        return None
    return np.asarray(h.vertices, dtype=np.float64)


_CACHE: OrderedDict[str, tuple[ConvexPiece, ...]] = OrderedDict()
_CACHE_SIZE = 256


def convex_pieces(
    mesh: PartMesh, cell: float = 0.02, max_patches: int = 64, min_thickness: float = 0.002
) -> list[ConvexPiece]:
    """The object's convex collision pieces (see the module docstring); cached by mesh hash."""
    h = hashlib.sha256(np.ascontiguousarray(mesh.vertices).tobytes())
    h.update(np.ascontiguousarray(mesh.faces).tobytes())
    h.update(repr((cell, max_patches, min_thickness)).encode())
    key = h.hexdigest()
    if key in _CACHE:
        _CACHE.move_to_end(key)
    else:
        _CACHE[key] = _decompose(mesh, cell, max_patches, min_thickness)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return list(_CACHE[key])


def _hollow_parts(mesh: PartMesh) -> set[int]:
    """Indices of the mesh's parts its category marks hollow (a vessel's belly, a bottle's neck); none for a
    mesh of no known category."""
    from services.simulator.objects import CATEGORIES

    cat = CATEGORIES.get(mesh.category)
    if cat is None:
        return set()
    names = {p.name for p in cat.parts if p.hollow}
    return {i for i, n in enumerate(mesh.part_names) if n in names}


def _bridges(faces: np.ndarray, tri: np.ndarray, pool: trimesh.Trimesh, gap: float) -> bool:
    """Does the hull of these faces (indices into ``tri``, (F, 3, 3)) reach more than ``gap`` into open space:
    a point of one of its faces (centroids, edge midpoints) outside the material and further than ``gap`` from
    the pooled surface? Four 90° patches of a bottle's 13 mm neck reach 3.7 mm in (their chords leave an
    18 mm bore); a patch of a solid tube, or of a gently curved wall, stays within the gap."""
    h = _hull(tri[faces].reshape(-1, 3), 1e-4)
    if h is None:
        return False
    hull = trimesh.convex.convex_hull(h)
    T = hull.vertices[hull.faces]
    probe = np.concatenate([T.mean(axis=1), (T + np.roll(T, 1, axis=1)).reshape(-1, 3) / 2])
    _, dist, _ = trimesh.proximity.closest_point(pool, probe)
    far = probe[dist > gap]
    if len(far) == 0:
        return False
    return bool((~pool.contains(far)).any())


def _bridge_free(
    faces: np.ndarray,
    tri: np.ndarray,
    centroids: np.ndarray,
    area: np.ndarray,
    pool: trimesh.Trimesh,
    depth: int,
) -> list[np.ndarray]:
    """A patch's faces, split in two (k-means, seeded) while its hull bridges open space (``_bridges``, with a
    gap of 1.5 mm), at most ``depth`` times."""
    if len(faces) == 0:
        return []
    if depth == 0 or len(faces) < 4 or not _bridges(faces, tri, pool, 0.0015):
        return [faces]
    from sklearn.cluster import KMeans

    lab = KMeans(n_clusters=2, n_init=1, random_state=0).fit(
        centroids[faces], sample_weight=area[faces] + 1e-12
    )
    return [
        part
        for c in (0, 1)
        for part in _bridge_free(faces[lab.labels_ == c], tri, centroids, area, pool, depth - 1)
    ]


def _decompose(mesh: PartMesh, cell: float, max_patches: int, min_thickness: float) -> tuple:
    pieces: list[ConvexPiece] = []
    pool_v, pool_f, pool_part = [], [], []
    sources = mesh.pieces or [
        (int(p), mesh.vertices, mesh.faces[mesh.face_part == p]) for p in np.unique(mesh.face_part)
    ]
    for part, v, f in sources:
        tm = trimesh.Trimesh(v, f, process=True)
        if len(tm.faces) == 0:
            continue
        if tm.is_watertight and tm.volume > 0:
            hull = tm.convex_hull
            if tm.is_convex or hull.volume <= 1.1 * tm.volume:
                pieces.append(ConvexPiece(int(part), np.asarray(hull.vertices, dtype=np.float64)))
                continue
        pool_v.append(np.asarray(tm.vertices))
        pool_f.append(np.asarray(tm.faces) + sum(len(x) for x in pool_v[:-1]))
        pool_part.append(np.full(len(tm.faces), int(part)))
    if pool_f:
        V, F, P = np.concatenate(pool_v), np.concatenate(pool_f), np.concatenate(pool_part)
        tri = V[F]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        k = int(np.clip(np.ceil(area.sum() / (cell * cell)), 1, min(max_patches, len(F))))
        centroids = tri.mean(axis=1)
        if k > 1:
            from sklearn.cluster import KMeans

            labels = (
                KMeans(n_clusters=k, n_init=1, random_state=0)
                .fit(centroids, sample_weight=area + 1e-12)
                .labels_
            )
        else:
            labels = np.zeros(len(F), int)
        pool = trimesh.Trimesh(V, F, process=False)
        hollow = _hollow_parts(mesh)
        for c in range(k):
            sel0 = np.flatnonzero(labels == c)
            if not len(sel0):
                continue
            split = int(np.bincount(P[sel0], weights=area[sel0]).argmax()) in hollow
            for sel in _bridge_free(sel0, tri, centroids, area, pool, 3 if split else 0):
                h = _hull(tri[sel].reshape(-1, 3), min_thickness)
                if h is not None:
                    part = int(np.bincount(P[sel], weights=area[sel]).argmax())
                    pieces.append(ConvexPiece(part, h))
    if not pieces:
        raise InvalidInputError("mesh", f"{mesh.category}: no convex collision piece could be made")
    return tuple(pieces)
