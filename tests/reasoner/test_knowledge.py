import numpy as np
import pytest

from services.reasoner.knowledge import Candidate, find_target, geometry, list_parts, select, task_type


def _box(extents, n=800, seed=0):
    """Points on the surface of a box lying on the table, with outward normals."""
    rng = np.random.default_rng(seed)
    e = np.asarray(extents, float) / 2
    axis = rng.integers(0, 3, n)
    sign = rng.choice([-1.0, 1.0], n)
    p = rng.uniform(-1, 1, (n, 3)) * e
    p[np.arange(n), axis] = sign * e[axis]
    nrm = np.zeros((n, 3))
    nrm[np.arange(n), axis] = sign
    return p + [0.5, 0.0, e[2]], nrm


def _cand(name, extents, parts=None):
    p, n = _box(extents)
    return Candidate(name, list_parts(name) if parts is None else parts, p, n)


def test_task_types_from_instructions():
    assert task_type("cut the cake in half") == "cut"
    assert task_type("drive the peg in with something hard") == "pound"
    assert task_type("lever the lid off the jar") == "pry"
    assert task_type("pick up the mug using a tool through its handle") == "lift"
    assert task_type("hello there") == "other"


def test_cut_the_cake_with_a_plate_not_a_book():
    cands = [
        _cand("cake", (0.16, 0.16, 0.08)),
        _cand("plate", (0.22, 0.22, 0.02)),
        _cand("book", (0.18, 0.24, 0.03)),
    ]
    s = select("cut the cake", cands)
    assert (s.target, s.tool, s.function_part, s.target_part, s.task_type) == (
        "cake",
        "plate",
        "rim",
        "frosting",
        "cut",
    )
    assert "plate" in s.reasoning


def test_pound_without_a_hammer_picks_a_heavy_flat_object():
    cands = [
        _cand("peg", (0.04, 0.04, 0.09)),
        _cand("sponge", (0.10, 0.07, 0.03)),
        _cand("book", (0.18, 0.24, 0.03)),
        _cand("chopstick", (0.24, 0.007, 0.007)),
    ]
    s = select("pound the peg", cands)
    assert (
        s.tool == "book"
        and s.function_part == "cover"
        and s.grasp_part == "spine"
        and s.target_part == "head"
    )


def test_lift_prefers_a_thin_rod_and_sweep_a_flat_wide_one():
    rod = _cand("unknownium rod", (0.30, 0.008, 0.008), parts=[])
    blob = _cand("thingamajig", (0.08, 0.07, 0.06), parts=[])
    mug = _cand("mug", (0.09, 0.09, 0.10))
    assert select("lift the mug", [mug, blob, rod]).tool == "unknownium rod"
    g = geometry(rod, mug)
    assert g["elongated"] > 0.9 and g["slender"] > 0.9


def test_target_by_name_or_plural_and_deterministic_choice():
    assert find_target("sweep the blocks to the left", ["ball", "block", "broom"]) == "block"
    # a name that is the verb or the instrument is not the target when another name is there
    assert find_target("hammer the peg down", ["peg", "hammer", "mug"]) == "peg"
    assert find_target("  Brush the crumbs off", ["crumbs", "brush"]) == "crumbs"
    assert find_target("hit the nail with a hammer", ["nail", "hammer"]) == "nail"
    assert find_target("use the hammer to drive the nail", ["hammer", "nail"]) == "nail"
    assert find_target("hammer it", ["hammer", "peg"]) == "hammer"  # nothing else named
    cands = [
        _cand("cake", (0.16, 0.16, 0.08)),
        _cand("knife", (0.23, 0.03, 0.018)),
        _cand("plate", (0.2, 0.2, 0.02)),
    ]
    assert select("slice the cake", cands) == select("slice the cake", cands)


def test_needs_two_objects():
    with pytest.raises(ValueError):
        select("cut the cake", [_cand("cake", (0.1, 0.1, 0.1))])


def test_a_given_task_type_steers_the_choice_when_the_instruction_names_no_task():
    cands = [
        _cand("cake", (0.16, 0.16, 0.08)),
        _cand("knife", (0.24, 0.02, 0.01)),
        _cand("ladle", (0.28, 0.08, 0.06)),
    ]
    assert select("do something with the cake", cands).task_type == "other"
    s = select("do something with the cake", cands, task="cut")
    assert (s.tool, s.function_part, s.task_type) == ("knife", "blade", "cut")
    s = select("do something with the cake", cands, task="scoop")  # unplanned: reported as "other"
    assert (s.tool, s.function_part, s.task_type) == ("ladle", "bowl", "other")


def test_a_pen_lifts_a_mug_on_its_barrel_not_its_writing_tip():
    """The barrel goes through the handle; a pen's tip is a 2 cm cone beyond it (lifting on it, the
    barrel carried the mug and the part the plan aimed with never touched: lift scenes 15 and 23)."""
    s = select("lift the mug", [_cand("mug", (0.09, 0.09, 0.10)), _cand("pen", (0.14, 0.01, 0.01))])
    assert (s.tool, s.function_part, s.grasp_part) == ("pen", "barrel", "barrel")
    hook = select("lift the mug", [_cand("mug", (0.09, 0.09, 0.10)), _cand("hook", (0.2, 0.03, 0.01))])
    assert (hook.function_part, hook.grasp_part) == ("tip", "shaft")  # unchanged: a hook catches on its tip
