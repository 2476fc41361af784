import numpy as np
import pytest
import trimesh

from services.common.camera import Intrinsics, depth_to_points, look_at, transform_points
from services.common.errors import InvalidInputError
from services.common.render import RaycastRenderer, RenderMesh

K = Intrinsics(fx=400.0, fy=410.0, cx=159.5, cy=121.0, width=320, height=240)


def _cam_at_origin() -> np.ndarray:
    return np.eye(4)  # OpenCV camera at the world origin looking along +z


def test_depth_of_a_tilted_plane_matches_the_formula():
    # Plane n·x = d with n tilted 25° about y; a big quad covering the view.
    a = np.radians(25)
    n = np.array([np.sin(a), 0.0, np.cos(a)])
    d = 1.2
    u = np.array([np.cos(a), 0.0, -np.sin(a)])
    v = np.array([0.0, 1.0, 0.0])
    c = n * d
    quad = np.array([c - 5 * u - 5 * v, c + 5 * u - 5 * v, c + 5 * u + 5 * v, c - 5 * u + 5 * v])
    r = RaycastRenderer([RenderMesh(quad, [[0, 1, 2], [0, 2, 3]], 1)])
    out = r.render(K, [_cam_at_origin()])
    uu, vv = np.meshgrid(np.arange(K.width), np.arange(K.height))
    rays = np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones_like(uu, dtype=float)], -1)
    expected = d / (rays @ n)  # z-depth = ray parameter when the ray has z = 1
    assert out.hit.all()
    assert np.abs(out.depth[0] - expected).max() < 1e-4
    # Normal in the camera frame faces the camera.
    np.testing.assert_allclose(out.normal[0, 100, 100], -n, atol=1e-5)


def test_depth_of_a_sphere_matches_the_formula():
    R, c = 0.25, np.array([0.05, -0.03, 1.5])
    s = trimesh.creation.icosphere(subdivisions=6, radius=R)
    r = RaycastRenderer([RenderMesh(s.vertices + c, s.faces, 3)])
    out = r.render(K, [_cam_at_origin()])
    uu, vv = np.meshgrid(np.arange(K.width), np.arange(K.height))
    ray = np.stack([(uu - K.cx) / K.fx, (vv - K.cy) / K.fy, np.ones_like(uu, dtype=float)], -1)
    a = (ray**2).sum(-1)
    b = -2 * ray @ c
    cc = c @ c - R**2
    disc = b**2 - 4 * a * cc
    inside = disc > 0.02 * (b**2).max()  # stay clear of the silhouette, where the tessellation differs
    t = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
    assert inside.sum() > 3000
    assert out.hit[0][inside].all()
    assert np.abs(out.depth[0][inside] - t[inside]).max() < 1e-4
    assert (out.instance[0][out.hit[0]] == 3).all()
    assert not out.hit[0][disc < 0].any()


def test_batched_views_equal_single_views_and_ids_are_per_mesh():
    box = trimesh.creation.box((0.2, 0.2, 0.2))
    ball = trimesh.creation.icosphere(3, 0.1)
    meshes = [
        RenderMesh(box.vertices + [0.3, 0, 0.1], box.faces, 1, face_part=np.full(len(box.faces), 7)),
        RenderMesh(ball.vertices + [-0.3, 0, 0.1], ball.faces, 2, face_part=np.full(len(ball.faces), 9)),
    ]
    r = RaycastRenderer(meshes)
    poses = [look_at(np.array([np.cos(t), np.sin(t), 0.8]), np.array([0, 0, 0.1])) for t in (0.3, 1.9, 3.5)]
    batch = r.render(K, poses)
    for i, T in enumerate(poses):
        one = r.render(K, [T])
        np.testing.assert_array_equal(one.triangle[0], batch.triangle[i])
        np.testing.assert_allclose(one.depth[0], batch.depth[i])
        np.testing.assert_array_equal(one.rgb[0], batch.rgb[i])
    assert set(np.unique(batch.instance)) == {0, 1, 2}
    assert set(np.unique(batch.part[batch.instance == 1])) == {7}
    assert set(np.unique(batch.part[batch.instance == 2])) == {9}
    # Triangle ids index the renderer's concatenated faces and agree with the instance image.
    hit = batch.hit
    np.testing.assert_array_equal(r.face_instance[batch.triangle[hit]], batch.instance[hit])
    # Barycentric hit points lie on the triangles (exact positions up to float32).
    tri = r.vertices[r.faces[batch.triangle[hit]]]
    uv = batch.bary[hit].astype(np.float64)
    p_bary = (1 - uv.sum(1))[:, None] * tri[:, 0] + uv[:, :1] * tri[:, 1] + uv[:, 1:] * tri[:, 2]
    assert np.abs(p_bary - batch.points_world()[hit]).max() < 1e-4


def test_backprojected_depth_lies_on_the_mesh():
    m = trimesh.creation.annulus(0.05, 0.12, 0.1)
    m.apply_translation([0.0, 0.0, 0.05])
    r = RaycastRenderer([RenderMesh(m.vertices, m.faces, 1)])
    T = look_at(np.array([0.5, -0.3, 0.45]), np.array([0.0, 0.0, 0.03]))
    out = r.render(K, [T])
    pts = transform_points(T, depth_to_points(out.depth[0], K)[out.hit[0]])
    _, dist, _ = trimesh.proximity.closest_point(m, pts[::7])
    assert len(pts) > 1000 and dist.max() < 1e-3


def test_bad_meshes_are_rejected_with_the_field_name():
    with pytest.raises(InvalidInputError, match="faces"):
        RenderMesh(np.zeros((3, 3)), np.zeros((0, 3), int), 1)
    with pytest.raises(InvalidInputError, match="faces"):
        RenderMesh(np.zeros((3, 3)), [[0, 1, 5]], 1)
    with pytest.raises(InvalidInputError, match="vertices"):
        RenderMesh(np.full((3, 3), np.nan), [[0, 1, 2]], 1)
    with pytest.raises(InvalidInputError, match="meshes"):
        RaycastRenderer([])
    r = RaycastRenderer([RenderMesh(np.eye(3), [[0, 1, 2]], 1)])
    with pytest.raises(InvalidInputError, match="T_world_camera"):
        r.render(K, [np.full((4, 4), np.nan)])
