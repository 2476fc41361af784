"""The CPU geometric part segmenter on analytic shapes built here (trimesh primitives, not the scene kit):
the faces of each primitive are the part's truth, the mesh is turned by a random rotation."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from services.segmenter.geometric import segment_parts


def _compose(pieces: list[tuple[str, trimesh.Trimesh]], seed: int = 0):
    """Pieces → turned vertices, faces, per-face true part name, face areas and the up vector."""
    v, f, names = [], [], []
    off = 0
    for name, m in pieces:
        v.append(m.vertices)
        f.append(m.faces + off)
        names += [name] * len(m.faces)
        off += len(m.vertices)
    v, f = np.concatenate(v), np.concatenate(f)
    rot = Rotation.random(random_state=seed).as_matrix()
    area = trimesh.Trimesh(v, f, process=False).area_faces
    return v @ rot.T + [0.1, -0.2, 0.7], f, np.array(names), area, rot[:, 2]


def _iou(pred: np.ndarray, true: np.ndarray, area: np.ndarray) -> float:
    return float(area[pred & true].sum() / area[pred | true].sum())


def _placed(m: trimesh.Trimesh, axis: str, at) -> trimesh.Trimesh:
    m = m.copy()
    if axis == "x":
        m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    elif axis == "y":
        m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    m.apply_translation(at)
    return m


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_hammer_splits_into_handle_and_head(seed):
    handle = _placed(trimesh.creation.cylinder(0.012, 0.28, sections=16), "x", (0.14, 0, 0.015))
    head = trimesh.creation.box((0.03, 0.11, 0.03))
    head.apply_translation((0.295, 0, 0.015))
    v, f, true, area, up = _compose([("handle", handle), ("head", head)], seed)
    seg = segment_parts(v, f, ["handle", "head"], up=up)
    assert seg.layout == "elongated"
    for part in ("handle", "head"):
        assert _iou(seg.face_mask(part), true == part, area) > 0.9, (part, seg.notes)


def test_a_thin_blade_is_the_blade_not_the_handle():
    """The blade has the smaller cross-section, yet it is flat: the round-ish thick box is the handle."""
    handle = trimesh.creation.box((0.11, 0.022, 0.018))
    handle.apply_translation((-0.055, 0, 0.009))
    blade = trimesh.creation.box((0.17, 0.03, 0.002))
    blade.apply_translation((0.085, 0, 0.009))
    v, f, true, area, up = _compose([("handle", handle), ("blade", blade)], 3)
    seg = segment_parts(v, f, ["handle", "blade"], up=up)
    assert _iou(seg.face_mask("blade"), true == "blade", area) > 0.9, seg.notes
    assert _iou(seg.face_mask("handle"), true == "handle", area) > 0.9, seg.notes


def test_a_rolling_pin_has_a_handle_at_both_ends():
    roller = _placed(trimesh.creation.cylinder(0.035, 0.25, sections=32), "x", (0, 0, 0.035))
    left = _placed(trimesh.creation.cylinder(0.012, 0.08, sections=16), "x", (-0.165, 0, 0.035))
    right = _placed(trimesh.creation.cylinder(0.012, 0.08, sections=16), "x", (0.165, 0, 0.035))
    v, f, true, area, up = _compose([("handle", left), ("roller", roller), ("handle", right)], 4)
    seg = segment_parts(v, f, ["handle", "roller"], up=up)
    assert _iou(seg.face_mask("handle"), true == "handle", area) > 0.85, seg.notes
    assert _iou(seg.face_mask("roller"), true == "roller", area) > 0.9, seg.notes


def test_an_upright_mug_finds_its_handle_and_rim():
    body = trimesh.creation.cylinder(0.04, 0.1, sections=40)
    body.apply_translation((0, 0, 0.05))
    handle = trimesh.creation.torus(0.03, 0.006, major_sections=24, minor_sections=10)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation((0.045, 0, 0.05))
    handle = trimesh.Trimesh(handle.vertices, handle.faces[handle.triangles_center[:, 0] > 0.042])
    v, f, true, area, up = _compose([("belly", body), ("handle", handle)], 5)
    seg = segment_parts(v, f, ["handle", "rim", "belly"], up=up)
    assert seg.layout == "upright"
    # where the handle meets the body (within ~8 % of its radius) it cannot be told from the body
    assert _iou(seg.face_mask("handle"), true == "handle", area) > 0.7, seg.notes
    rim = seg.face_mask("rim")
    z = (v[f].mean(1) - v.mean(0)) @ up
    assert rim.any() and (z[rim] > 0.03).all()  # the rim is the top band of the body


def test_one_part_or_none_is_the_whole_object_and_bad_meshes_are_refused():
    box = trimesh.creation.box((0.3, 0.03, 0.003))
    for parts in ([], ["ruler"]):
        seg = segment_parts(box.vertices, box.faces, parts)
        assert seg.layout == "whole" and seg.face_mask(parts[0] if parts else "ruler").all()
    with pytest.raises(ValueError, match="no faces"):
        segment_parts(box.vertices, np.zeros((0, 3), int), ["handle", "head"])
