import numpy as np
import pytest
from pydantic import ValidationError

from services.common.camera import (
    Intrinsics,
    depth_to_points,
    invert,
    look_at,
    project,
    transform_points,
    validate_pose,
)
from services.common.errors import InvalidInputError


def test_intrinsics_rejects_degenerate_values():
    with pytest.raises(ValidationError, match="fx"):
        Intrinsics(fx=0, fy=500, cx=320, cy=240, width=640, height=480)
    with pytest.raises(ValidationError, match="fy"):
        Intrinsics(fx=500, fy=float("nan"), cx=320, cy=240, width=640, height=480)
    with pytest.raises(ValidationError, match="principal point"):
        Intrinsics(fx=500, fy=500, cx=2000, cy=240, width=640, height=480)
    with pytest.raises(ValidationError, match="width"):
        Intrinsics(fx=500, fy=500, cx=0, cy=0, width=0, height=480)


def test_backproject_then_project_is_identity():
    K = Intrinsics(fx=52.0, fy=51.0, cx=31.8, cy=24.4, width=64, height=48)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 2.0, (48, 64))
    pts = depth_to_points(depth, K)
    uv = project(K, pts)
    uu, vv = np.meshgrid(np.arange(64), np.arange(48))
    np.testing.assert_allclose(uv[..., 0], uu, atol=1e-9)
    np.testing.assert_allclose(uv[..., 1], vv, atol=1e-9)
    np.testing.assert_allclose(pts[..., 2], depth)


def test_missing_depth_becomes_nan_and_shape_is_checked():
    K = Intrinsics.from_fov(8, 6, 60)
    d = np.ones((6, 8))
    d[0, 0], d[1, 1] = 0, np.nan
    pts = depth_to_points(d, K)
    assert np.isnan(pts[0, 0]).all() and np.isnan(pts[1, 1]).all() and np.isfinite(pts[2, 2]).all()
    with pytest.raises(InvalidInputError, match="depth"):
        depth_to_points(np.ones((5, 8)), K)


def test_look_at_points_z_at_target_and_keeps_up_in_image():
    T = look_at(np.array([1.0, 0.5, 0.8]), np.array([0.2, 0.1, 0.0]))
    z = T[:3, 2]
    d = np.array([0.2, 0.1, 0.0]) - np.array([1.0, 0.5, 0.8])
    np.testing.assert_allclose(z, d / np.linalg.norm(d))
    assert T[2, 1] < 0  # image "down" points down in the world
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    p = np.array([[0.3, -0.2, 0.1]])
    np.testing.assert_allclose(transform_points(invert(T), transform_points(T, p)), p, atol=1e-12)


def test_validate_pose_names_the_problem():
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        validate_pose(bad, "camera_pose")
    with pytest.raises(InvalidInputError, match="shape"):
        validate_pose(np.eye(3))
    with pytest.raises(InvalidInputError, match="rotation"):
        validate_pose(np.diag([1.0, 1.0, -1.0, 1.0]))


def test_intrinsics_accept_a_3x3_matrix():
    import pytest
    from pydantic import ValidationError

    from services.common.camera import Intrinsics

    k = [[600.0, 0, 320.0], [0, 610.0, 240.0], [0, 0, 1]]
    a = Intrinsics(K=k, width=640, height=480)
    assert (a.fx, a.fy, a.cx, a.cy) == (600.0, 610.0, 320.0, 240.0)
    assert Intrinsics.model_validate({"K": k, "width": 640, "height": 480}) == a
    for bad, needle in (
        ({"K": [[1, 2], [3, 4]]}, "3×3"),
        ({"K": [[600, 5, 320], [0, 610, 240], [0, 0, 1]]}, "no skew"),
        ({"K": k, "fx": 600.0}, "not both"),
        ({"K": "x"}, "3×3"),
    ):
        with pytest.raises(ValidationError, match=needle):
            Intrinsics(**bad, width=640, height=480)
