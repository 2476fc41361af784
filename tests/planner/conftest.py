import pytest

from services.planner.skills import RegionGeometry
from services.simulator.objects import build_object
from services.simulator.scene import rot_z, translation


def part_region(category: str, part: str, seed: int = 0, at=(0.5, 0.0), yaw: float = 0.0, n: int = 3000):
    """Ground-truth region of a scene-kit part, placed on the table at ``at`` (m) with ``yaw`` (rad)."""
    m = build_object(category, seed)
    T = translation([at[0], at[1], 0.0]) @ rot_z(yaw)
    v = m.vertices @ T[:3, :3].T + T[:3, 3]
    return RegionGeometry.from_faces(v, m.faces[m.face_part == m.part_names.index(part)], n, seed=seed)


@pytest.fixture
def region():
    return part_region
