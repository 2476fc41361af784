"""Execute a plan as the planner returned it: PD position and velocity targets interpolated from the
trajectory, the gripper closed after the ``grasp`` segment and checked, then the rest of the trajectory.

Two modes, always reported: ``physical`` (the tool is held by friction only; its slip in the hand is
measured) and ``attached`` (after a grasp that passes the check the tool is fixed to the hand, so the task
criterion measures the plan, not the grip). No re-planning happens here.

A grasp counts when both fingers push on the tool with at least ``grasp_min_force`` newtons, the contact
normal within ``grasp_max_angle_deg`` of the fingers' closing axis (the hand's y axis).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from services.common.errors import InvalidInputError
from services.common.robot import ARM_JOINTS, FINGER_LINKS, HOME, MAX_OPENING
from services.simulator.physics.world import Body, PhysicsWorld

MODES = ("physical", "attached")
ROBOT_LINKS = [f"panda_link{i}" for i in range(8)] + ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
Monitor = Callable[[PhysicsWorld, str], None]


@dataclass
class Execution:
    """What happened: the grasp check, slip of the tool in the hand (physical mode), the segments run,
    the poses of every body at the end of each segment (key frames) and, if it stopped early, why."""

    mode: str
    grasp_ok: bool = False
    grasp_forces: tuple[float, float] = (0.0, 0.0)
    slip_deg: float = 0.0
    slip_m: float = 0.0
    segments: list[str] = field(default_factory=list)
    key_frames: list[tuple[str, dict[str, list]]] = field(default_factory=list)  # "panda:<link>" too
    failure: str | None = None
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return {
            "mode": self.mode,
            "grasp_ok": self.grasp_ok,
            "grasp_forces": [round(f, 3) for f in self.grasp_forces],
            "slip_deg": round(self.slip_deg, 3),
            "slip_m": round(self.slip_m, 5),
            "segments": self.segments,
            "failure": self.failure,
            "sim_seconds": round(self.seconds, 3),
        }


def _trajectory(plan: dict) -> tuple[np.ndarray, np.ndarray, list[tuple[str, int, int]]]:
    traj = (plan or {}).get("trajectory")
    if not traj:
        raise InvalidInputError("plan", "has no trajectory (the plan failed or was not made)")
    names = traj["joint_names"]
    if list(names) != ARM_JOINTS:
        raise InvalidInputError("plan.trajectory.joint_names", f"expected {ARM_JOINTS}, got {names}")
    P = np.asarray(traj["positions"], dtype=np.float64)
    t = np.asarray(traj["times"], dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 7 or len(P) != len(t) or len(P) < 2 or not np.isfinite(P).all():
        raise InvalidInputError("plan.trajectory", f"positions {P.shape} and times {t.shape} do not match")
    segs = [(s["name"], int(s["start"]), int(s["end"])) for s in traj["segments"]]
    return P, t, segs


def _rotation_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))))


def grasp_check(world: PhysicsWorld, tool: Body) -> tuple[bool, tuple[float, float]]:
    """Both fingers push on the tool (force ≥ threshold, normal near the closing axis)."""
    s = world.settings
    axis = world.panda.link_pose("panda_hand")[:3, 1]
    cos_max = np.cos(np.radians(s.grasp_max_angle_deg))
    forces = []
    for link in FINGER_LINKS:
        f = 0.0
        for c in world.contacts(tool, link):
            if abs(float(c.normal @ axis)) >= cos_max:
                f += c.force
        forces.append(f)
    ok = all(f >= s.grasp_min_force for f in forces)
    return ok, (forces[0], forces[1])


def execute(
    world: PhysicsWorld, tool: Body, plan: dict, mode: str = "attached", monitor: Monitor | None = None
) -> Execution:
    """Run ``plan`` (the planner's ``PlanOutput.to_dict()``) on ``world`` (bodies added, no Panda yet)."""
    if mode not in MODES:
        raise InvalidInputError("mode", f"{mode!r} is not one of {MODES}")
    s = world.settings
    P, t, segs = _trajectory(plan)
    opening = float((plan.get("grasp") or {}).get("opening", MAX_OPENING / 2))
    q0 = np.concatenate([P[0], [opening, opening]]) if len(P) else HOME
    panda = world.add_panda(q0)
    tool.component.set_solver_position_iterations(max(s.position_iterations, s.tool_position_iterations))
    ex = Execution(mode)
    t0 = world.time
    world.settle(s.settle_time)
    finger = opening
    T_hand_tool0 = None
    sub = max(1, round(float(np.median(np.diff(t))) / s.timestep))

    def frame(name: str) -> None:
        poses = {b: bd.pose.tolist() for b, bd in world.bodies.items()}
        poses |= {f"panda:{n}": panda.link_pose(n).tolist() for n in ROBOT_LINKS}
        ex.key_frames.append((name, poses))

    for name, a, b in segs:
        ex.segments.append(name)
        for i in range(max(a, 1), b):
            q_prev, q_next = P[i - 1], P[i]
            dt = max(t[i] - t[i - 1], 1e-6)
            qd = (q_next - q_prev) / dt
            for k in range(sub):
                u = (k + 1) / sub
                panda.command(q_prev + u * (q_next - q_prev), qd, finger)
                world.step()
                if monitor is not None:
                    monitor(world, name)
        frame(name)
        if name == "grasp":
            finger = s.grip_target
            for _ in range(round(s.close_time / s.timestep)):
                panda.command(P[b - 1], np.zeros(7), finger)
                world.step()
            ex.grasp_ok, ex.grasp_forces = grasp_check(world, tool)
            frame("closed")
            if not ex.grasp_ok:
                ex.failure = "grasp lost: the fingers do not both push on the tool"
                break
            T_hand_tool0 = np.linalg.inv(panda.link_pose("panda_hand")) @ tool.pose
            if mode == "attached":
                world.attach(tool)
    if ex.failure is None:
        for _ in range(round(s.hold_time / s.timestep)):
            panda.command(P[-1], np.zeros(7), finger)
            world.step()
            if monitor is not None:
                monitor(world, "hold")
        frame("end")
    if T_hand_tool0 is not None:
        T_now = np.linalg.inv(panda.link_pose("panda_hand")) @ tool.pose
        d = np.linalg.inv(T_hand_tool0) @ T_now
        ex.slip_deg, ex.slip_m = _rotation_deg(d[:3, :3]), float(np.linalg.norm(d[:3, 3]))
    ex.seconds = world.time - t0
    return ex
