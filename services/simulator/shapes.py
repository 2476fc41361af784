"""Part-labelled triangle meshes and the primitive builders the object library composes.

Object frame: metres, z up; the object rests on the plane z = 0 in its stable pose, with the centre of
its xy bounding box at the origin. Every face carries a part label (an index into ``part_names``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh
import trimesh.creation as tc
from shapely.geometry import Point, Polygon
from trimesh.transformations import euler_matrix

from services.common.errors import InvalidInputError

_MIN_FACE_AREA = 1e-12  # m²; faces below this are degenerate and dropped


@dataclass
class PartMesh:
    """A triangle mesh whose faces are labelled with named parts.

    vertices (V, 3) float64 m, object frame; faces (F, 3) int64; face_part (F,) int64 index into
    ``part_names``; vertex_colors (V, 3) float64 in [0, 1]. ``pieces``: the primitives the object was built
    from, ``(part index, vertices (n, 3), faces (m, 3))`` in the object frame — what physics makes its
    convex collision shapes from (None for meshes read from files).
    """

    category: str
    vertices: np.ndarray
    faces: np.ndarray
    face_part: np.ndarray
    part_names: list[str]
    vertex_colors: np.ndarray
    pieces: list[tuple[int, np.ndarray, np.ndarray]] | None = field(default=None, repr=False, compare=False)

    def to_trimesh(self) -> trimesh.Trimesh:
        """A trimesh (not processed, so face order and labels are kept) with a ``part`` face attribute."""
        m = trimesh.Trimesh(self.vertices, self.faces, process=False)
        m.visual.vertex_colors = np.clip(np.round(self.vertex_colors * 255), 0, 255).astype(np.uint8)
        m.face_attributes["part"] = self.face_part.astype(np.int32)
        return m

    @property
    def extents(self) -> np.ndarray:
        """(3,) axis-aligned size in the object frame, m."""
        return self.vertices.max(axis=0) - self.vertices.min(axis=0)

    def face_areas(self) -> np.ndarray:
        """(F,) face areas in m²."""
        v = self.vertices[self.faces]
        return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)

    def subdivided(self, min_faces: int) -> PartMesh:
        """Midpoint subdivision (each face → 4, in order) until at least ``min_faces`` faces; labels and
        vertex colours carried over. Used to make large meshes for benchmarks."""
        from trimesh.remesh import subdivide

        v, f, part, colors = self.vertices, self.faces, self.face_part, self.vertex_colors
        while len(f) < min_faces:
            v, f, attrs = subdivide(v, f, vertex_attributes={"c": colors})
            colors, part = attrs["c"], np.repeat(part, 4)  # face i becomes faces 4i … 4i+3
        return PartMesh(self.category, v, f, part, list(self.part_names), colors, self.pieces)

    def part_areas(self) -> np.ndarray:
        """(P,) total area of each part in m²."""
        return np.bincount(self.face_part, weights=self.face_areas(), minlength=len(self.part_names))


def pose(at: Sequence[float] = (0, 0, 0), rpy: Sequence[float] = (0, 0, 0)) -> np.ndarray:
    """(4, 4) transform: rotation from roll-pitch-yaw (rad, static xyz) then translation ``at`` (m)."""
    T = euler_matrix(*rpy, axes="sxyz")
    T[:3, 3] = at
    return T


_AXIS_RPY = {"x": (0.0, np.pi / 2, 0.0), "y": (-np.pi / 2, 0.0, 0.0), "z": (0.0, 0.0, 0.0)}


def box(extents: Sequence[float], at: Sequence[float] = (0, 0, 0), rpy: Sequence[float] = (0, 0, 0)):
    """Axis-aligned box of ``extents`` (m) centred at ``at``, rotated by ``rpy``."""
    return tc.box(extents=extents, transform=pose(at, rpy))


def cylinder(
    radius: float, length: float, axis: str = "z", at: Sequence[float] = (0, 0, 0), sections: int = 24
) -> trimesh.Trimesh:
    """Closed cylinder along ``axis`` ('x', 'y' or 'z'), centred at ``at``."""
    return tc.cylinder(radius=radius, height=length, sections=sections, transform=pose(at, _AXIS_RPY[axis]))


def ellipsoid(
    radii: Sequence[float], at: Sequence[float] = (0, 0, 0), subdivisions: int = 2
) -> trimesh.Trimesh:
    """Ellipsoid with semi-axes ``radii`` (m) centred at ``at``."""
    m = tc.icosphere(subdivisions=subdivisions, radius=1.0)
    m.apply_scale(1.0)
    m.vertices *= np.asarray(radii, dtype=np.float64)
    m.vertices += np.asarray(at, dtype=np.float64)
    return m


def revolve(
    profile: Sequence[Sequence[float]],
    sections: int = 40,
    at: Sequence[float] = (0, 0, 0),
    axis: str = "z",
    scale_xy: Sequence[float] = (1.0, 1.0),
) -> trimesh.Trimesh:
    """Surface of revolution of a (radius, z) polyline about +z, then laid along ``axis`` at ``at``.

    ``scale_xy`` squashes the cross-section (before the axis change) into an ellipse.
    """
    m = tc.revolve(np.asarray(profile, dtype=np.float64), sections=sections)
    m.vertices[:, 0] *= scale_xy[0]
    m.vertices[:, 1] *= scale_xy[1]
    m.apply_transform(pose(at, _AXIS_RPY[axis]))
    return m


def extrude(
    outline_xy: Sequence[Sequence[float]], thickness: float, z0: float = 0.0, rpy: Sequence[float] = (0, 0, 0)
) -> trimesh.Trimesh:
    """Prism of a simple polygon (xy, m) extruded by ``thickness`` along +z from ``z0``, then rotated."""
    m = tc.extrude_polygon(Polygon(np.asarray(outline_xy, dtype=np.float64)), thickness)
    m.apply_translation([0, 0, z0])
    m.apply_transform(pose((0, 0, 0), rpy))
    return m


def tube(path: Sequence[Sequence[float]], radius: float, sections: int = 10) -> trimesh.Trimesh:
    """Closed tube of circular cross-section swept along a 3D polyline (m)."""
    return tc.sweep_polygon(Point(0, 0).buffer(radius, max(2, sections // 4)), np.asarray(path, dtype=float))


def torus(
    major: float, minor: float, at: Sequence[float] = (0, 0, 0), axis: str = "z", sections: int = 32
) -> trimesh.Trimesh:
    """Torus of ``major``/``minor`` radii (m) around ``axis``, centred at ``at``."""
    m = tc.torus(major, minor, major_sections=sections, minor_sections=max(8, sections // 3))
    m.apply_transform(pose(at, _AXIS_RPY[axis]))
    return m


def arc(center: Sequence[float], radius: float, a0: float, a1: float, plane: str = "xz", n: int = 14):
    """(n, 3) points on a circular arc from angle a0 to a1 (rad) in ``plane`` around ``center``."""
    t = np.linspace(a0, a1, n)
    c, s = radius * np.cos(t), radius * np.sin(t)
    z = np.zeros_like(t)
    pts = {"xz": (c, z, s), "yz": (z, c, s), "xy": (c, s, z)}[plane]
    return np.stack(pts, axis=1) + np.asarray(center, dtype=np.float64)


def centre_of_mass(pieces: Sequence[np.ndarray]) -> np.ndarray:
    """Uniform-density centre of mass (3,) of convex primitives given by their vertices ((n, 3) each, any
    frame): the volume-weighted centroids of their convex hulls — what physics weighs, since it makes its
    collision shapes convex. The mean vertex when no piece has a volume."""
    w, c = [], []
    for v in pieces:
        try:
            h = trimesh.convex.convex_hull(v)
        except Exception:  # a flat or degenerate piece has no volume to weigh
            continue
        with np.errstate(invalid="ignore", divide="ignore"):
            vol = float(h.volume)
        if vol > 1e-12:
            w.append(vol)
            c.append(h.center_mass)
    if not w:
        return np.concatenate(pieces).mean(axis=0)
    return np.average(np.asarray(c), axis=0, weights=np.asarray(w))


def rest_rotation(vertices: np.ndarray, pieces: Sequence[np.ndarray]) -> np.ndarray:
    """The smallest rotation (3, 3) that stands the object (``vertices`` (V, 3), z up, built lying as it
    should) on the nearest stable facet of its convex hull, for the centre of mass of ``pieces``.

    A primitive laid along x rests on an edge of its polygonal section (a 10-sided chopstick 18° off a
    face), a taper or a heavy head tilts it (a mallet 5°, a ladle 10°): left so, physics tips or rolls it
    before anything touches it (a ladle's far end moved 43 mm, a chopstick rolled 2–7 mm off the planned
    grasp). Among the hull's stable facets (``trimesh.poses.compute_stable_poses``, quasi-static) the one
    whose outward normal is nearest to −z is turned onto −z about the horizontal axis between them."""
    try:
        hull = trimesh.convex.convex_hull(vertices)
        poses, _ = trimesh.poses.compute_stable_poses(
            hull, center_mass=centre_of_mass(pieces), sigma=0.0, n_samples=1
        )
    except Exception:  # a flat hull (no volume) lies as built
        return np.eye(3)
    if len(poses) == 0:
        return np.eye(3)
    downs = np.asarray([P[:3, :3].T @ [0.0, 0.0, -1.0] for P in poses])  # each facet's normal, object frame
    d = downs[int(np.argmax(-downs[:, 2]))]
    axis = np.cross(d, [0.0, 0.0, -1.0])
    s, c = float(np.linalg.norm(axis)), float(-d[2])
    if s < 1e-9:
        return np.eye(3)
    k = axis / s  # Rodrigues about the axis between them (trimesh.geometry.align_vectors adds a twist)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * (K @ K)


class Builder:
    """Collects labelled pieces for one object; ``colors`` maps each part name to an RGB in [0, 1]."""

    def __init__(
        self,
        category: str,
        part_names: Sequence[str],
        colors: dict[str, Sequence[float]],
        rest: bool = True,
    ):
        self.category = category
        self.rest = rest  # stand the object on its nearest stable facet (``rest_rotation``); not a ball
        self.part_names = list(part_names)
        self._index = {n: i for i, n in enumerate(self.part_names)}
        self.colors = colors
        self._pieces: list[tuple[int, trimesh.Trimesh]] = []

    def add(self, part: str, mesh: trimesh.Trimesh) -> Builder:
        """Label every face of ``mesh`` with ``part`` (which must be one of the category's parts)."""
        if part not in self._index:
            raise KeyError(f"{self.category}: unknown part {part!r}; parts are {self.part_names}")
        self._pieces.append((self._index[part], mesh))
        return self

    def build(self) -> PartMesh:
        """Concatenate the pieces, drop degenerate faces and move the rest pose onto z = 0."""
        if not self._pieces:
            raise InvalidInputError("pieces", f"{self.category}: no geometry")
        verts, faces, labels, colors = [], [], [], []
        off = 0
        for label, m in self._pieces:
            v = np.asarray(m.vertices, dtype=np.float64)
            f = np.asarray(m.faces, dtype=np.int64)
            tri = v[f]
            area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            f = f[area > _MIN_FACE_AREA]
            verts.append(v)
            faces.append(f + off)
            labels.append(np.full(len(f), label, dtype=np.int64))
            colors.append(
                np.tile(np.asarray(self.colors[self.part_names[label]], dtype=np.float64), (len(v), 1))
            )
            off += len(v)
        V = np.concatenate(verts)
        F = np.concatenate(faces)
        raw = [np.asarray(m.vertices, dtype=np.float64) for _, m in self._pieces]
        R = rest_rotation(V, raw) if self.rest else np.eye(3)
        V = V @ R.T
        lo, hi = V.min(axis=0), V.max(axis=0)
        shift = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        V = V - shift
        missing = set(range(len(self.part_names))) - set(np.unique(np.concatenate(labels)).tolist())
        if missing:
            raise InvalidInputError("parts", f"{self.category}: parts without faces: {sorted(missing)}")
        pieces = [
            (label, v @ R.T - shift, np.asarray(m.faces, dtype=np.int64))
            for (label, m), v in zip(self._pieces, raw, strict=True)
        ]
        return PartMesh(
            self.category, V, F, np.concatenate(labels), self.part_names, np.concatenate(colors), pieces
        )
