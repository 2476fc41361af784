import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.common.camera import Intrinsics
from services.common.render import RaycastRenderer, RenderMesh
from services.grounder.metrics import pose_error, visible_surface_discrepancy
from services.simulator.objects import build_object

K = Intrinsics.from_fov(160, 120, 50)


def _depth(v, f):
    return RaycastRenderer([RenderMesh(v, f, 1)]).render(K, [np.eye(4)]).depth[0].astype(np.float64)


def _about(axis_point, rotvec, v):
    R = Rotation.from_rotvec(rotvec).as_matrix()
    return (v - axis_point) @ R.T + axis_point


def test_vsd_is_zero_for_a_spin_the_camera_cannot_see_and_large_for_a_visible_one():
    stick = build_object("stick", 0)  # a cylinder along x; the camera looks at it from above, 0.4 m away
    v = stick.vertices + [-0.1, 0.0, 0.4]
    axis = v.mean(0)
    gt = _depth(v, stick.faces)
    spin = _depth(_about(axis, [np.radians(20.0), 0, 0], v), stick.faces)  # about its own axis
    yaw = _depth(_about(axis, [0, 0, np.radians(20.0)], v), stick.faces)  # in the image plane
    assert visible_surface_discrepancy(gt, gt, gt) == 0.0
    assert visible_surface_discrepancy(spin, gt, gt) < 0.1
    assert visible_surface_discrepancy(yaw, gt, gt) > 0.5
    # The rotation error says the opposite for the spin: it is a 20° error about a non-declared axis.
    T = np.eye(4)
    E = np.eye(4)
    E[:3, :3] = Rotation.from_rotvec([np.radians(20.0), 0, 0]).as_matrix()
    assert pose_error(E, T, stick.vertices, None)[0] == pytest.approx(20.0, abs=1e-6)


def test_vsd_ignores_what_an_occluder_hides_and_rejects_bad_shapes():
    box = build_object("block", 0)
    v = box.vertices + [0.0, 0.0, 0.4]
    gt = _depth(v, box.faces)
    shifted = _depth(v + [0.0, 0.0, 0.02], box.faces)  # 2 cm further away: every visible pixel is off
    assert visible_surface_discrepancy(shifted, gt, gt) == 1.0
    wall = np.where(gt > 0, 0.1, 0.0)  # an occluder at 0.1 m hides the whole object: nothing to compare
    assert visible_surface_discrepancy(shifted, gt, wall) == 1.0
    with pytest.raises(ValueError, match="shape"):
        visible_surface_discrepancy(gt, gt[:-1], gt)
