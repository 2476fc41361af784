import numpy as np
import pytest

from services.grounder.region import sample_surface
from services.planner.keyposes import RegionGeometry
from services.simulator.objects import build_object
from services.simulator.scene import rot_z, translation


def part_region(category: str, part: str, seed: int = 0, at=(0.5, 0.0), yaw: float = 0.0, n: int = 3000):
    """Ground-truth region of a scene-kit part, placed on the table at ``at`` (m) with ``yaw`` (rad)."""
    m = build_object(category, seed)
    T = translation([at[0], at[1], 0.0]) @ rot_z(yaw)
    v = m.vertices @ T[:3, :3].T + T[:3, 3]
    faces = m.faces[m.face_part == m.part_names.index(part)]
    pts, fi = sample_surface(v, faces, n, seed=seed)
    tri = v[faces[fi]]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return RegionGeometry.from_points(pts, nrm)


@pytest.fixture
def region():
    return part_region
