"""The slowed segments of a trajectory: the same path, walked no faster than the limit."""

import numpy as np
import pytest

from services.planner.motion import _concat, slowed


def _line(a: float, b: float, n: int) -> np.ndarray:
    q = np.zeros((n, 7))
    q[:, 0] = np.linspace(a, b, n)
    return q


def _position(q: np.ndarray) -> np.ndarray:
    """A hand that sits at (q0, q1, q2) m: speeds are easy to state."""
    return np.asarray(q[:3], dtype=np.float64)


def test_a_slowed_segment_keeps_its_path_and_ends_and_caps_the_speed():
    dt = 0.05
    traj = _concat(
        [("pre", _line(0.0, 0.1, 5)), ("push", _line(0.1, 0.3, 5)), ("back", _line(0.3, 0.2, 3))], dt
    )
    out = slowed(traj, {"push": 0.02}, _position)
    names = [n for n, _, _ in out.segments]
    assert names == ["pre", "push", "back"]
    assert np.allclose(np.diff(out.times), dt)
    seg = {n: (a, b) for n, a, b in out.segments}
    # The segments still tile the samples: each starts where the previous ended.
    assert seg["pre"][0] == 0 and seg["pre"][1] == seg["push"][0] and seg["push"][1] == seg["back"][0]
    assert seg["back"][1] == len(out.positions)
    a, b = seg["push"]
    x = out.positions[a - 1 : b, 0]  # from the sample the push starts at to its last
    assert x[0] == pytest.approx(0.1) and x[-1] == pytest.approx(0.3)
    assert np.all(np.diff(x) > 0)  # the same straight path, forward only
    assert np.max(np.abs(np.diff(x))) / dt <= 0.02 + 1e-9
    # 0.2 m at 0.02 m/s: 10 s, to within one time step.
    assert (b - a) * dt == pytest.approx(10.0, abs=dt)
    # The other segments are as planned, sample for sample.
    assert np.allclose(out.positions[: seg["pre"][1]], traj.positions[: traj.segments[0][2]])
    assert np.allclose(out.positions[seg["back"][0] :], traj.positions[traj.segments[2][1] :])


def test_no_limit_or_a_limit_faster_than_the_plan_changes_nothing():
    traj = _concat([("pre", _line(0.0, 0.1, 5)), ("push", _line(0.1, 0.3, 5))], 0.05)
    assert slowed(traj, {}, _position) is traj
    fast = slowed(traj, {"push": 10.0}, _position)
    assert np.allclose(fast.positions, traj.positions) and fast.segments == traj.segments
