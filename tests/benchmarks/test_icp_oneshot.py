"""The one-shot ICP baseline: FPFH + RANSAC + ICP recovers a known rigid motion of the demonstration, the
demonstration's regions land on the matching parts, and a dissimilar candidate scores lower."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.benchmarks import icp_oneshot as icp


def _moved(cloud: icp.Cloud, T: np.ndarray) -> icp.Cloud:
    return icp.Cloud(cloud.points @ T[:3, :3].T + T[:3, 3], cloud.normals @ T[:3, :3].T, cloud.part)


@pytest.mark.parametrize("task", ["pound", "cut", "sweep"])
def test_match_recovers_a_known_rigid_motion_and_carries_the_parts(task):
    demo, grasp, function = icp.demonstration(task)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("zyx", [70, 20, -35], degrees=True).as_matrix()
    T[:3, 3] = [0.45, -0.2, 0.03]
    other = icp.demonstration(task, n=3000)[0]  # the same shape, other samples
    target = _moved(other, T)
    m = icp.match(demo, target, "same", seed=0)
    assert m.score > 0.9
    dR = Rotation.from_matrix(m.T[:3, :3] @ T[:3, :3].T).magnitude()
    assert np.degrees(dR) < 5 and np.linalg.norm(m.T[:3, 3] - T[:3, 3]) < 0.01
    for part in {grasp, function}:
        idx = icp.carry(demo, part, m.T, target, m.threshold)
        assert icp.majority(target.part[idx]) == part
        assert np.mean(target.part[idx] == part) > 0.8


def test_a_dissimilar_candidate_scores_lower():
    demo, _, _ = icp.demonstration("pound")  # a hammer
    same = icp.demonstration("pound", n=3000)[0]
    pm = icp.build_object("ball", 3)
    ball = icp.Cloud.sample(pm.to_trimesh(), pm.part_names, pm.face_part, 3000, 0)
    assert icp.match(demo, same, "hammer").score > icp.match(demo, ball, "ball").score + 0.3
