import numpy as np
import pytest

from services.common.camera import Intrinsics, invert, look_at
from services.common.errors import InvalidInputError
from services.common.geometry import point_map
from services.common.render import RaycastRenderer, RenderMesh
from services.grounder.config import PROFILES
from services.grounder.metrics import pose_error
from services.grounder.registration import register, visible_points
from services.reconstructor.backends.oracle import random_perturbation
from services.simulator.objects import CATEGORIES, build_object

K = Intrinsics.from_fov(320, 240, 55)


def _observe(name, seed, noise=0.002):
    pm_ = build_object(name, seed)
    T_wc = look_at(np.array([0.35, -0.2, 0.3]), np.array([0.0, 0.0, 0.03]))
    T_co = invert(T_wc)
    v = pm_.vertices @ T_co[:3, :3].T + T_co[:3, 3]
    out = RaycastRenderer([RenderMesh(v, pm_.faces, 1)]).render(K, [np.eye(4)])
    d = out.depth[0].astype(np.float64)
    d = np.where(d > 0, d + np.random.default_rng(seed).normal(0, noise, d.shape), 0)
    return pm_, v, T_co, point_map(d.astype(np.float32), K)[out.hit[0]]


@pytest.mark.parametrize(("name", "seed"), [("hammer", 0), ("mug", 1), ("knife", 2), ("kettle", 3)])
def test_icp_recovers_a_15_degree_5_cm_perturbation(name, seed):
    pm_, v, T_co, observed = _observe(name, seed)
    P = random_perturbation(np.random.default_rng(seed), 15.0, 0.05, v.mean(0))
    v_pert = v @ P[:3, :3].T + P[:3, 3]
    reg = register(v_pert, pm_.faces, observed, K)
    assert reg.ok, reg.reason
    rot, trans = pose_error(reg.T @ P, T_co, pm_.vertices, None)
    assert rot <= 3.0 and trans <= 0.005, (rot, trans)


def test_a_registration_that_cannot_fit_is_reported_not_used():
    pm_, v, _, observed = _observe("hammer", 0)
    far = observed + [0.0, 0.0, 1.0]  # the observation is 1 m behind the mesh
    reg = register(v, pm_.faces, far[:300], K)
    assert not reg.ok and reg.reason


def test_registration_bad_input():
    pm_, v, _, observed = _observe("hammer", 0)
    with pytest.raises(InvalidInputError, match="observed"):
        register(v, pm_.faces, np.full((100, 3), np.nan), K)
    with pytest.raises(InvalidInputError, match="faces"):
        register(v, np.zeros((0, 3), int), observed, K)


def test_visible_points_from_a_camera_pose_equal_those_of_the_moved_mesh():
    pm_, v, _, _ = _observe("mug", 1)
    P = random_perturbation(np.random.default_rng(3), 15.0, 0.05, v.mean(0))
    moved = v @ P[:3, :3].T + P[:3, 3]
    a, na = visible_points(moved, pm_.faces, K, 2, with_normals=True)
    b, nb = visible_points(v, pm_.faces, K, 2, with_normals=True, T_mesh_camera=invert(P))
    # Same pixels hit; the points differ only by the pose.
    assert len(a) == len(b)
    np.testing.assert_allclose(b @ P[:3, :3].T + P[:3, 3], a, atol=1e-6)
    np.testing.assert_allclose(nb @ P[:3, :3].T, na, atol=1e-6)


@pytest.mark.parametrize("profile", sorted(PROFILES))
@pytest.mark.parametrize(("name", "seed"), [("bread", 4), ("block", 5), ("spatula", 6)])
def test_both_profiles_recover_a_perturbation_of_other_shapes(profile, name, seed):
    pm_, v, T_co, observed = _observe(name, seed)
    P = random_perturbation(np.random.default_rng(seed), 15.0, 0.05, v.mean(0))
    v_pert = v @ P[:3, :3].T + P[:3, 3]
    reg = register(v_pert, pm_.faces, observed, K, PROFILES[profile], seed=seed)
    assert reg.ok, reg.reason
    rot, trans = pose_error(reg.T @ P, T_co, pm_.vertices, CATEGORIES[name].symmetry)
    assert rot <= 3.0 and trans <= 0.005, (rot, trans)
