"""The robot's start state and the table height a plan uses: from the request (``robot``), or the table
estimated from the depth image.

World frame = the Panda's base frame (origin at the base, z up), metres and radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.common.robot import HOME

_COS_LEVEL = float(np.cos(np.deg2rad(10.0)))  # a table point's normal is within 10° of +z


@dataclass(frozen=True)
class TableEstimate:
    """``z``: the table top's height (m) or None; ``points``: the level points that support it; ``reason``
    why nothing was found."""

    z: float | None
    points: int
    reason: str | None = None


def estimate_table(
    points_world: np.ndarray,
    normals_world: np.ndarray,
    object_points_world: np.ndarray,
    below: float = 0.05,
    above: float = 0.02,
    bin_size: float = 0.002,
    min_points: int = 200,
) -> TableEstimate:
    """The height of the level surface the objects stand on.

    ``points_world``, ``normals_world`` (N, 3): the depth image's points outside every object mask and their
    normals; ``object_points_world`` (M, 3): the objects' points. Of the points whose normal is within 10° of
    +z and whose height lies in [lowest object point − ``below``, lowest + ``above``] (the lowest object point
    is the 2nd percentile of their heights), the most populated ``bin_size`` height bin (smoothed over three
    bins) wins; the estimate is the median height of the points within one bin of it."""
    p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(normals_world, dtype=np.float64).reshape(-1, 3)
    obj = np.asarray(object_points_world, dtype=np.float64).reshape(-1, 3)
    obj = obj[np.isfinite(obj).all(axis=1)]
    if len(obj) == 0:
        return TableEstimate(None, 0, "no object points with depth")
    ok = np.isfinite(p).all(axis=1) & np.isfinite(n).all(axis=1)
    p, n = p[ok], n[ok]
    low = float(np.percentile(obj[:, 2], 2.0))
    z = p[(n[:, 2] > _COS_LEVEL) & (p[:, 2] > low - below) & (p[:, 2] < low + above), 2]
    if len(z) < min_points:
        return TableEstimate(
            None,
            len(z),
            f"only {len(z)} level points near the objects' base (z ≈ {low:.3f} m), {min_points} needed: "
            "is T_world_camera the camera's pose in the robot's base frame?",
        )
    edges = np.arange(low - below, low + above + bin_size, bin_size)
    hist, _ = np.histogram(z, edges)
    smooth = np.convolve(hist, np.ones(3), mode="same")
    k = int(np.argmax(smooth))
    centre = 0.5 * (edges[k] + edges[k + 1])
    near = z[np.abs(z - centre) <= 1.5 * bin_size]
    return TableEstimate(float(np.median(near)), len(near))


@dataclass(frozen=True)
class RobotState:
    """``start_q`` (9,): 7 arm joints (rad) + 2 finger openings (m); ``table_z`` (m); where each came from."""

    start_q: np.ndarray
    table_z: float
    sources: dict = field(default_factory=dict)

    def describe(self) -> dict:
        """JSON-safe: what the plan started from (``start_joints``, ``table_z`` and where each came from)."""
        return {
            "start_joints": self.start_q[:7].tolist(),
            "gripper_width": float(2 * self.start_q[7]),
            "table_z": self.table_z,
            "sources": dict(self.sources),
        }


def robot_state(robot: dict | None, estimate: TableEstimate | None = None) -> RobotState | str:
    """The request's ``robot`` record (None: home, table at z = 0) → the state to plan from, or why there is
    none (``table`` was 'estimate' and ``estimate`` found nothing)."""
    robot = robot or {}
    q = HOME.copy()
    sources = {"start_joints": "home", "table_z": "default (z = 0)"}
    if robot.get("joints") is not None:
        q[:7] = np.asarray(robot["joints"], dtype=np.float64)
        sources["start_joints"] = "request"
    width = float(robot.get("gripper_width", 0.08))
    q[7:] = width / 2
    table = robot.get("table", 0.0)
    if table == "estimate":
        if estimate is None or estimate.z is None:
            why = "not estimated" if estimate is None else estimate.reason
            return f"robot.table 'estimate': no table found in the depth image ({why})"
        table_z = estimate.z
        sources["table_z"] = f"estimated from the depth image ({estimate.points} level points)"
    else:
        table_z = float(table)
        if robot.get("table") is not None:
            sources["table_z"] = "request"
    return RobotState(q, table_z, sources)
