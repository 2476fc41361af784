import numpy as np
import pytest
import trimesh

from services.common.errors import InvalidInputError
from services.common.geometry import OBB
from services.common.render import RaycastRenderer, RenderMesh
from services.grounder.config import FusionSettings, ViewSettings
from services.grounder.fusion import FusionError, backproject, fuse, largest_cluster
from services.grounder.metrics import region_iou
from services.grounder.single_view import single_view_region
from services.grounder.views import render_views, view_poses
from services.simulator.noise import corrupt_masks


def _labelled_box():
    """A 0.2 × 0.1 × 0.05 m box; the +x face (2 triangles) is part 1, the rest part 0."""
    m = trimesh.creation.box((0.2, 0.1, 0.05))
    part = (m.triangles_center[:, 0] > 0.099).astype(int)
    assert part.sum() == 2
    return m, part


def test_views_look_at_the_centre_from_the_configured_layout():
    c = np.array([0.1, -0.2, 0.5])
    poses = view_poses(c, 0.1, np.array([0.0, 0.0, 1.0]), ViewSettings())
    assert len(poses) == 8
    elev = []
    for T in poses:
        d = c - T[:3, 3]
        np.testing.assert_allclose(T[:3, 2], d / np.linalg.norm(d), atol=1e-12)
        elev.append(np.degrees(np.arcsin(-T[2, 2])))
    np.testing.assert_allclose(sorted(elev), [-35.26] * 4 + [35.26] * 4, atol=1e-6)
    dists = [np.linalg.norm(T[:3, 3] - c) for T in poses]
    np.testing.assert_allclose(dists, dists[0])


def test_backprojected_points_are_exact_surface_points_of_the_masked_part():
    m, part = _labelled_box()
    mv = render_views(m.vertices, m.faces, np.array([0.0, 0.0, 1.0]), face_part=part)
    masks = mv.result.part == 1 + 1
    pts, nrm, tri, _view = backproject(mv.renderer, mv.result, masks)
    assert len(pts) > 1000
    np.testing.assert_allclose(pts[:, 0], 0.1, atol=1e-9)  # on the plane x = 0.1
    assert np.all(np.abs(pts[:, 1]) <= 0.05 + 1e-9) and np.all(np.abs(pts[:, 2]) <= 0.025 + 1e-9)
    np.testing.assert_allclose(nrm, np.tile([1.0, 0.0, 0.0], (len(nrm), 1)), atol=1e-9)
    assert set(part[tri]) == {1}
    region = fuse(mv.renderer, mv.result, masks)
    np.testing.assert_allclose(region.area, 0.1 * 0.05, rtol=1e-9)  # the two triangles of that face
    np.testing.assert_allclose(region.centroid, [0.1, 0, 0], atol=2e-3)
    np.testing.assert_allclose(sorted(region.obb.extents), [0, 0.05, 0.1], atol=1e-3)
    assert region_iou(region.points, m.vertices, m.faces, part == 1, pred_normals=region.normals) > 0.97


def test_dbscan_drops_a_far_noise_blob_and_keeps_a_twin_part():
    rng = np.random.default_rng(0)
    a = rng.uniform(-0.02, 0.02, (2000, 3))
    b = rng.uniform(-0.02, 0.02, (1500, 3)) + [0.3, 0, 0]  # a second instance of similar size
    noise = rng.uniform(-0.003, 0.003, (60, 3)) + [0, 0.3, 0]  # a small false-positive blob
    pts = np.concatenate([a, b, noise])
    keep, n = largest_cluster(pts, eps=0.01, min_ratio=0.35)
    assert n == 3 and keep[:3500].all() and not keep[3500:].any()
    keep_paper, _ = largest_cluster(pts, eps=0.01, min_ratio=1.0)
    assert keep_paper[:2000].all() and not keep_paper[2000:].any()


def test_dbscan_beats_the_raw_union_on_corrupted_masks():
    m, part = _labelled_box()
    mv = render_views(m.vertices, m.faces, np.array([0.0, 0.0, 1.0]), face_part=part)
    masks = mv.result.part == 1 + 1
    bad = corrupt_masks(
        masks,
        np.random.default_rng(3),
        max_morph_px=0,
        blobs_per_view=2,
        drop_views=0,
        support=mv.result.hit & ~masks,
    )
    db = fuse(mv.renderer, mv.result, bad)
    raw = fuse(mv.renderer, mv.result, bad, FusionSettings(dbscan=False))
    iou = [region_iou(r.points, m.vertices, m.faces, part == 1, pred_normals=r.normals) for r in (db, raw)]
    assert iou[0] > iou[1]


def test_single_view_ablation_sees_only_the_visible_side():
    s = trimesh.creation.icosphere(4, 0.05)
    s.apply_translation([0, 0, 0.5])
    r = RaycastRenderer([RenderMesh(s.vertices, s.faces, 1)])
    from services.common.camera import Intrinsics, depth_to_points

    K = Intrinsics.from_fov(320, 240, 40)
    out = r.render(K, [np.eye(4)])
    pm = depth_to_points(out.depth[0], K)
    region = single_view_region(pm, out.hit[0], K, 0.1)
    assert region.points[:, 2].max() < 0.5 + 1e-3  # nothing of the far half
    assert 0.3 < region_iou(region.points, s.vertices, s.faces, np.ones(len(s.faces), bool)) < 0.55
    normals_toward_camera = np.einsum("ij,ij->i", region.normals, -region.points) > 0
    assert normals_toward_camera.mean() > 0.99


def test_obb_of_an_analytic_box():
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (5000, 3)) * [0.1, 0.03, 0.01]
    R = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])[:3, :3]
    obb = OBB.from_points(p @ R.T + [0.5, 0, 0])
    np.testing.assert_allclose(
        obb.extents, [0.2, 0.06, 0.02], rtol=0.05
    )  # uniform samples, not the box itself
    assert abs(abs(obb.rotation[:, 0] @ R[:, 0]) - 1) < 1e-3
    np.testing.assert_allclose(obb.center, [0.5, 0, 0], atol=2e-3)


def test_bad_inputs():
    m, part = _labelled_box()
    mv = render_views(m.vertices, m.faces, face_part=part)
    with pytest.raises(FusionError, match="masks"):
        fuse(mv.renderer, mv.result, np.zeros_like(mv.result.hit))
    with pytest.raises(InvalidInputError, match="masks"):
        fuse(mv.renderer, mv.result, np.ones((2, 3, 4), bool))
    with pytest.raises(Exception, match="faces"):
        render_views(m.vertices, np.zeros((0, 3), int))
    with pytest.raises(Exception, match="radius"):
        view_poses(np.zeros(3), float("nan"))
