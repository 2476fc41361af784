"""Region → heat map / mask / per-point scores, against analytic answers."""

from __future__ import annotations

import numpy as np
import pytest

from services.common.camera import Intrinsics
from services.evaluation.adapters import point_scores, region_heatmap, region_mask, visible_pixels

K = Intrinsics(fx=100.0, fy=100.0, cx=31.5, cy=23.5, width=64, height=48)


def _plane(z: float, x0: float, x1: float, y0: float, y1: float, step: float = 0.0005) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(x0, x1, step), np.arange(y0, y1, step))
    return np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)], axis=1)


def test_a_point_projects_to_its_pixel_and_the_heat_peaks_there():
    p = np.array(
        [[0.1, -0.05, 1.0]]
    )  # u = 100 · 0.1 + 31.5 = 41.5 → 42 (round half to even: 42), v = 18.5 → 18
    occ = visible_pixels(p, K)
    assert occ.sum() == 1 and occ[18, 42]
    heat = region_heatmap(p, K, sigma_px=2.0)
    assert heat.max() == 1.0 and np.unravel_index(heat.argmax(), heat.shape) == (18, 42)
    assert heat[18, 46] == pytest.approx(np.exp(-(4**2) / (2 * 2.0**2)), rel=1e-3)
    assert not visible_pixels(np.array([[0.0, 0.0, -1.0], [5.0, 0.0, 1.0]]), K).any()  # behind / outside


def test_hidden_points_do_not_count():
    front = _plane(1.0, -0.05, 0.05, -0.05, 0.05)  # a square 1 m away
    back = _plane(1.2, -0.05, 0.05, -0.05, 0.05)  # the same square behind it
    depth = np.full((48, 64), 1.0)  # the camera sees the front square (and, elsewhere, nothing nearer)
    m_front = region_mask(front, K, depth)
    m_back = region_mask(back, K, depth)
    # The front square covers 100 · 0.1 = 10 px each way.
    assert 90 <= m_front.sum() <= 130
    assert not m_back.any()
    assert region_mask(back, K, None).sum() > 0  # without depth nothing is hidden


def test_point_scores_decay_with_distance():
    cloud = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.03, 0.0, 0.0], [1.0, 0.0, 0.0]])
    s = point_scores(cloud, np.array([[0.0, 0.0, 0.0]]), sigma=0.01)
    assert s == pytest.approx(np.exp(-(np.array([0.0, 0.01, 0.03, 1.0]) ** 2) / (2 * 0.01**2)))
    rel = point_scores(cloud, np.array([[0.0, 0.0, 0.0]]))  # σ = 2 % of the cloud's diagonal (1 m)
    assert rel[1] == pytest.approx(np.exp(-(0.01**2) / (2 * 0.02**2)))
    assert not point_scores(cloud, np.zeros((0, 3))).any()
