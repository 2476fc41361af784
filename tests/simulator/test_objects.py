import re

import numpy as np
import pytest

from services.simulator.objects import CATEGORIES, build_object
from services.simulator.task_table import CORE_TASKS, TASKS, check_table

FORBIDDEN = {"body", "area", "wall", "edge", "surface", "base", "upper", "interior"}
ESTABLISHED = {"cooking surface"}


def test_library_has_at_least_forty_categories_with_hints():
    assert len(CATEGORIES) >= 40
    for c in CATEGORIES.values():
        assert c.material in {"hard", "soft"} and c.density > 0
        assert len(set(c.part_names)) == len(c.part_names)
        for p in c.parts:
            assert set(p.hints()) == {"sharp", "flat", "thin", "hollow", "graspable"}
        assert any(p.graspable for p in c.parts) or c.material == "soft" or len(c.parts) > 1


@pytest.mark.parametrize("name", sorted(CATEGORIES))
def test_part_names_use_the_papers_vocabulary(name):
    for part in CATEGORIES[name].part_names:
        words = part.split()
        assert 1 <= len(words) <= 2 and re.fullmatch(r"[a-z ]+", part), part
        assert part in ESTABLISHED or not (set(words) & FORBIDDEN), f"{name}: vague part name {part!r}"


@pytest.mark.parametrize("name", sorted(CATEGORIES))
def test_every_category_builds_for_twenty_seeds(name):
    sizes = set()
    for seed in range(20):
        m = build_object(name, seed)
        assert m.faces.shape[1] == 3 and len(m.faces) > 0
        assert np.isfinite(m.vertices).all()
        assert m.face_areas().min() > 1e-12, "degenerate face"
        assert m.face_part.shape == (len(m.faces),)
        assert m.face_part.min() >= 0 and m.face_part.max() < len(m.part_names)
        assert (m.part_areas() > 0).all(), "a part without faces"
        assert abs(m.vertices[:, 2].min()) < 1e-9, "object must rest on z = 0"
        lo, hi = m.vertices[:, :2].min(0), m.vertices[:, :2].max(0)
        np.testing.assert_allclose((lo + hi) / 2, 0, atol=1e-9)
        assert 0.01 < m.extents.max() < 0.5, "object size outside tabletop range"
        sizes.add(tuple(np.round(m.extents, 5)))
    assert len(sizes) >= 15, "sizes/proportions must vary with the seed"


def test_same_seed_same_mesh_and_different_seed_differs():
    a, b, c = build_object("kettle", 7), build_object("kettle", 7), build_object("kettle", 8)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.face_part, b.face_part)
    np.testing.assert_array_equal(a.vertex_colors, b.vertex_colors)
    assert a.vertices.shape != c.vertices.shape or not np.allclose(a.vertices, c.vertices)


def test_unknown_category_lists_the_known_ones():
    with pytest.raises(KeyError, match="hammer"):
        build_object("lightsaber", 0)


def test_task_table_is_consistent_with_the_library():
    check_table()
    assert set(CORE_TASKS) <= set(TASKS) and len(TASKS) >= 10
    for t in TASKS.values():
        assert t.targets and len(t.tools) >= 4 and len(t.templates) >= 4
        assert all("{target}" in s for s in t.templates)
    # Unusual tools are part of the ground truth.
    assert TASKS["cut"].tools["plate"].function_part == "rim"
    assert "book" in TASKS["pound"].tools
    assert "ruler" in TASKS["sweep"].tools


def test_a_hollow_profile_has_walls_of_its_thickness_and_an_open_mouth():
    import itertools

    import trimesh

    from services.simulator.objects.library import hollow_profile

    outer = [(0.0, 0.0), (0.03, 0.0), (0.03, 0.1), (0.015, 0.13), (0.012, 0.16)]
    prof, labels = hollow_profile(outer, ["a", "a", "b", "b"], 0.002, lip="c")
    assert labels == ["a", "a", "b", "b", "c", "b", "b", "a", "a"]
    assert prof[0] == (0.0, 0.0) and prof[-1] == (0.0, 0.002) and prof[5] == (0.010, 0.16)
    from shapely.geometry import LineString, Point, Polygon

    wall = Polygon(prof)
    assert wall.is_valid
    # Every point of the outer profile is 2 mm from the inner one (the wall's thickness), bar the lip.
    inner = LineString(prof[5:])
    for a, b in itertools.pairwise(outer):
        for u in np.linspace(0.1, 0.9, 5):
            p = Point((1 - u) * a[0] + u * b[0], (1 - u) * a[1] + u * b[1])
            assert abs(p.distance(inner) - 0.002) < 2e-4, (a, b, u)
    # The bottle built on it is open: a vertical ray down its axis reaches the inside floor.
    m = build_object("bottle", 3)
    tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
    c = (m.vertices[:, :2].min(0) + m.vertices[:, :2].max(0)) / 2
    loc, _, _ = tm.ray.intersects_location([[*c, 1.0]], [[0.0, 0.0, -1.0]])
    assert abs(loc[:, 2].max() - 0.002) < 1e-6  # the first thing hit is the floor, 2 mm up


def test_a_polygonal_rod_built_on_its_edge_is_stood_on_a_face():
    """A 10-sided rod along x has a vertex at the bottom as revolved; the builder turns it 18° about x onto a
    face (a flat strip the length of the rod), and a box, already on a face, is left as built."""
    import trimesh

    from services.simulator.shapes import Builder, rest_rotation, revolve

    rod = revolve([(0.0, 0.0), (0.004, 0.0), (0.004, 0.2), (0.0, 0.2)], 10, axis="x")
    v = np.asarray(rod.vertices)
    assert np.sum(v[:, 2] < v[:, 2].min() + 1e-6) == 2  # an edge down: the two ends of one vertex line
    R = rest_rotation(v, [v])
    assert np.degrees(np.arccos(np.clip(R[0, 0], -1, 1))) == pytest.approx(0.0, abs=1e-6)  # x stays
    assert np.degrees(np.arccos(np.clip(R[2, 2], -1, 1))) == pytest.approx(18.0, abs=0.01)
    m = Builder("rod", ["rod"], {"rod": (0.5, 0.5, 0.5)}).add("rod", rod).build()
    low = m.vertices[m.vertices[:, 2] < 1e-6]
    assert len(low) == 4 and np.ptp(low[:, 0]) == pytest.approx(0.2) and np.ptp(low[:, 1]) > 0.002
    box = trimesh.creation.box((0.1, 0.05, 0.02))
    assert np.allclose(rest_rotation(np.asarray(box.vertices), [np.asarray(box.vertices)]), np.eye(3))
