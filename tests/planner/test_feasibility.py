"""The closed loop's feasibility check on hand-built tools lying on the table (world frame, z up, m)."""

import numpy as np
import pytest
import trimesh

from services.planner.config import FeasibilitySettings
from services.planner.feasibility import check_feasibility, function_geometry, robust_extents
from services.planner.skills import RegionGeometry


def _on_table(mesh: trimesh.Trimesh, xy=(0.45, 0.2)) -> trimesh.Trimesh:
    mesh = mesh.copy()
    mesh.apply_translation([xy[0], xy[1], -mesh.bounds[0, 2]])
    return mesh


def _region(mesh: trimesh.Trimesh, n: int = 2000) -> RegionGeometry:
    pts, fi = trimesh.sample.sample_surface_even(mesh, n, seed=0)
    return RegionGeometry.from_points(pts, mesh.face_normals[fi])


def _target() -> trimesh.Trimesh:
    return _on_table(trimesh.creation.box([0.08, 0.08, 0.05]), (0.55, -0.15))


def _check(mesh, task="cut", grasp=None, fn=None, **names):
    target = _target()
    top = target.bounds[1, 2]
    tfn = RegionGeometry.from_points(
        np.array([[0.55 + dx, -0.15 + dy, top] for dx in (-0.03, 0, 0.03) for dy in (-0.03, 0, 0.03)]),
        np.tile([0.0, 0.0, 1.0], (9, 1)),
    )
    return check_feasibility(
        task,
        mesh,
        target,
        grasp or _region(mesh),
        fn or _region(mesh),
        tfn,
        {"tool": "ruler", "grasp_part": "ruler", "function_part": "ruler", **names},
    )


def test_a_flat_steel_ruler_cannot_be_grasped_and_says_why():
    ruler = _on_table(trimesh.creation.box([0.30, 0.03, 0.001]))
    v = _check(ruler)
    assert not v.feasible and v.code == "no_grasp"
    assert "lies 1 mm high" in v.reason and "clears the table" in v.reason


def test_a_3_mm_ruler_is_held_by_the_fingertips():
    ruler = _on_table(trimesh.creation.box([0.30, 0.03, 0.003]))
    v = _check(ruler)
    assert v.checks["grasp"]["grasps"] > 0, v.reason


def test_a_book_lying_flat_has_no_pair_that_fits_the_opening():
    book = _on_table(trimesh.creation.box([0.24, 0.19, 0.025]))
    spine = book.copy()
    keep = np.flatnonzero(spine.face_normals[:, 0] < -0.9)  # the −x side face only
    spine.update_faces(np.isin(np.arange(len(spine.faces)), keep))
    v = _check(book, "pound", grasp=_region(spine, 400), tool="book", grasp_part="spine")
    assert not v.feasible and v.code in ("no_antipodal_pair", "no_grasp")
    assert "book" in v.reason and ("80 mm" in v.reason or "clears the table" in v.reason)


def test_function_geometry_against_the_task():
    s = FeasibilitySettings()
    block = _region(trimesh.creation.box([0.10, 0.04, 0.03]))
    blade = _region(trimesh.creation.box([0.12, 0.03, 0.002]))
    assert function_geometry("cut", blade, s)[0] is None
    why, m = function_geometry("cut", block, s)
    assert "mm thick at its thinnest" in why and m["extents"][0] == pytest.approx(0.03, abs=0.003)
    strict = FeasibilitySettings(pour_min_concave=0.15)
    assert function_geometry("pour", block, s)[0] is None  # off by default (outside-only meshes)
    assert function_geometry("pour", block, strict)[0].startswith("is not hollow")
    cup = trimesh.creation.annulus(0.03, 0.035, 0.08)  # an open tube: its inner wall faces inwards
    assert function_geometry("pour", _region(cup), strict)[0] is None
    assert "thin" in function_geometry("pound", blade, s)[0]
    assert function_geometry("sweep", blade, s)[0] is None


def test_robust_extents_ignore_stray_points():
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.06, -0.015, -0.001], [0.06, 0.015, 0.001], (2000, 3))
    pts[:10, 2] = 0.05  # a few stray points 5 cm off the blade
    assert robust_extents(pts)[0] < 0.003


def test_a_stick_within_reach_is_feasible_for_pound():
    stick = _on_table(trimesh.creation.box([0.25, 0.025, 0.025]), (0.40, 0.10))
    v = _check(stick, "pound", tool="stick")
    assert v.feasible, v.reason
    assert v.checks["reach"]["pairs_tried"] >= 1 and "variant" in v.checks["reach"]


def test_the_checks_grasps_round_trip_through_arrays_for_the_planner():
    from services.planner.grasps import grasps_from_arrays, grasps_to_arrays

    stick = _on_table(trimesh.creation.box([0.25, 0.025, 0.025]), (0.40, 0.10))
    v = _check(stick, "pound", tool="stick")
    back = grasps_from_arrays(grasps_to_arrays(v.grasps))
    assert len(back) == len(v.grasps) > 0
    for a, b in zip(v.grasps, back, strict=True):
        np.testing.assert_array_equal(a.T_world_ee, b.T_world_ee)
        assert (a.width, a.score, a.details) == (b.width, b.score, b.details)
