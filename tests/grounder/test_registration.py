import numpy as np
import pytest

from services.common.camera import Intrinsics, invert, look_at
from services.common.errors import InvalidInputError
from services.common.render import RaycastRenderer, RenderMesh
from services.grounder.metrics import pose_error
from services.grounder.pointmap import point_map
from services.grounder.registration import register
from services.reconstructor.backends.oracle import random_perturbation
from services.simulator.objects import build_object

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
