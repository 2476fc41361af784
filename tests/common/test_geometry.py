import numpy as np
import pytest

from services.common.camera import Intrinsics, look_at
from services.common.errors import InvalidInputError
from services.common.geometry import depth_to_meters, masked_crop, orient_outward, point_map, to_world

K = Intrinsics(fx=100.0, fy=100.0, cx=31.5, cy=23.5, width=64, height=48)


def test_uint16_millimetres_and_float_metres_agree():
    mm = np.full((48, 64), 1234, np.uint16)
    mm[0, 0] = 0
    m = np.full((48, 64), 1.234, np.float32)
    m[0, 0] = np.nan
    a, b = point_map(mm, K), point_map(m, K)
    np.testing.assert_allclose(a[1:, 1:], b[1:, 1:], atol=1e-6)
    assert np.isnan(a[0, 0]).all() and np.isnan(b[0, 0]).all()
    np.testing.assert_allclose(a[23, 40], [(40 - 31.5) / 100 * 1.234, (23 - 23.5) / 100 * 1.234, 1.234])


def test_crop_keeps_geometry_and_shifts_the_principal_point():
    depth = np.full((48, 64), 0.8)
    mask = np.zeros((48, 64), bool)
    mask[10:20, 30:45] = True
    rgb = np.zeros((48, 64, 3), np.uint8)
    c = masked_crop(rgb, depth, mask, K, margin=2)
    assert c.box == (28, 8, 47, 22)
    assert c.intrinsics.cx == 31.5 - 28 and c.intrinsics.cy == 23.5 - 8
    assert c.valid_points().shape == (150, 3)
    full = point_map(depth, K)
    np.testing.assert_allclose(c.points[2, 2], full[10, 30])
    assert np.isnan(c.points[0, 0]).all()


def test_world_transform():
    T = look_at(np.array([1.0, 0.0, 1.0]), np.zeros(3))
    p = to_world(np.array([[0.0, 0.0, np.sqrt(2.0)]]), T)
    np.testing.assert_allclose(p, [[0, 0, 0]], atol=1e-12)
    with pytest.raises(InvalidInputError, match="T_world_camera"):
        to_world(np.zeros((1, 3)), np.full((4, 4), np.nan))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mask": np.zeros((48, 64), bool)}, "mask"),
        ({"mask": np.ones((10, 10), bool)}, "mask"),
        ({"depth": np.zeros((48, 64))}, "depth"),
        ({"depth": np.ones((48, 63))}, "depth"),
        ({"rgb": np.zeros((48, 64), np.uint8)}, "rgb"),
        ({"depth": np.ones((48, 64), np.int32)}, "depth"),
    ],
)
def test_bad_inputs_name_the_field(kwargs, field):
    args = {
        "rgb": np.zeros((48, 64, 3), np.uint8),
        "depth": np.ones((48, 64)),
        "mask": np.ones((48, 64), bool),
    }
    args.update(kwargs)
    with pytest.raises(InvalidInputError) as e:
        masked_crop(args["rgb"], args["depth"], args["mask"], K)
    assert e.value.field == field


def test_depth_must_be_two_dimensional():
    with pytest.raises(InvalidInputError, match="depth"):
        depth_to_meters(np.ones((4, 4, 1)))


def _outward(V, F, centre):
    """Each face's normal points away from ``centre`` (a convex piece's inside point)."""
    tri = V[F]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return np.einsum("ij,ij->i", n, tri.mean(axis=1) - centre) > 0


def test_orient_outward_rewinds_scrambled_faces_of_closed_and_open_pieces():
    """Two boxes, one with 40 % of its faces flipped, the other wholly inside out, and a box without its
    top (an open shell, like an alpha shape's surface): every face comes back facing away from its own
    box's centre, and the count says how many were turned."""
    import trimesh

    rng = np.random.default_rng(0)
    a = trimesh.creation.box((0.1, 0.2, 0.3))
    b = trimesh.creation.box((0.05, 0.05, 0.05))
    b.apply_translation([1.0, 0.0, 0.0])
    c = trimesh.creation.icosphere(2, 0.04)
    c.apply_translation([0.0, 1.0, 0.0])
    Fa = a.faces.copy()
    bad = rng.random(len(Fa)) < 0.4
    Fa[bad] = Fa[bad][:, ::-1]
    Fb = b.faces[:, ::-1] + len(a.vertices)
    keep = c.face_normals[:, 2] < 0.5  # the sphere's top cap removed: an open bowl
    Fc = c.faces[keep].copy()
    flipped_c = rng.random(len(Fc)) < 0.5
    Fc[flipped_c] = Fc[flipped_c][:, ::-1]
    V = np.concatenate([a.vertices, b.vertices, c.vertices])
    F = np.concatenate([Fa, Fb, Fc + len(a.vertices) + len(b.vertices)])
    out, k = orient_outward(V, F)
    na, nb = len(Fa), len(Fb)
    assert _outward(V, out[:na], [0, 0, 0]).all()
    assert _outward(V, out[na : na + nb], [1.0, 0, 0]).all()
    assert _outward(V, out[na + nb :], [0, 1.0, 0]).all()
    assert k == bad.sum() + nb + flipped_c.sum()
    again, k2 = orient_outward(V, out)
    np.testing.assert_array_equal(again, out)
    assert k2 == 0
