"""Pound.

Description: strike the target (a peg or a nail) on its head with the tool's function part, driving it down.

Randomisation: the scene kit's (target and tool categories, sizes, placement, camera); the nail's joint is
fixed by the thresholds.

Model: the target is kinematic and moves only along world −z, as a 1-DoF prismatic joint with Coulomb
friction (a nail in soft wood): at rest it stays unless the downward contact force from the tool plus its
weight exceeds ``pound_static_friction``; moving, it accelerates by (force + weight − kinetic friction) /
``pound_effective_mass`` and stops when that is negative, at most ``pound_max_depth`` deep.

Success: the tool's function part touched the target's head part, and the target went down by at least
``pound_min_depth``. Measures: depth, peak contact force (N), impact speed (m/s, the tool's speed at first
contact), the force share of the function part.
"""

from __future__ import annotations

import numpy as np

from services.simulator.physics.tasks import task
from services.simulator.physics.tasks.base import TaskCheck, TaskContext, TaskResult
from services.simulator.physics.world import PhysicsWorld

G = 9.81


@task("pound")
class Pound(TaskCheck):
    def setup(self, world: PhysicsWorld, ctx: TaskContext) -> None:
        super().setup(world, ctx)
        self.T0 = ctx.target.pose
        ctx.target.component.set_kinematic(True)
        self.depth, self.v = 0.0, 0.0
        self.peak, self.fn_force, self.other_force = 0.0, 0.0, 0.0
        self.head_hit = False
        self.impact_speed = float("nan")

    def on_step(self, world: PhysicsWorld, segment: str) -> None:
        ctx, th, dt = self.ctx, self.th, world.settings.timestep
        down = 0.0
        for c in world.contacts(ctx.tool, ctx.target):
            if c.force <= 0.0:  # shapes within the contact offset, not touching: no hit, no impact
                continue
            f_z = c.force * abs(float(c.normal[2]))
            down += f_z
            self.peak = max(self.peak, c.force)
            if c.part_a == ctx.tool_function:
                self.fn_force += c.force
                if c.part_b == ctx.target_part:
                    self.head_hit = True
            else:
                self.other_force += c.force
            if not np.isfinite(self.impact_speed):
                self.impact_speed = float(np.linalg.norm(ctx.tool.component.get_linear_velocity()))
        m = th.pound_effective_mass
        drive = down + m * G
        if self.v <= 0.0 and drive <= th.pound_static_friction:
            self.v = 0.0
            return
        self.v = max(0.0, self.v + (drive - th.pound_kinetic_friction) / m * dt)
        self.depth = min(th.pound_max_depth, self.depth + self.v * dt)
        T = self.T0.copy()
        T[2, 3] -= self.depth
        from services.simulator.physics.world import to_pose

        ctx.target.component.set_kinematic_target(to_pose(T))

    def evaluate(self, world: PhysicsWorld, execution) -> TaskResult:
        th = self.th
        total = self.fn_force + self.other_force
        flags = {"function_part_on_head": self.head_hit, "driven_down": self.depth >= th.pound_min_depth}
        return TaskResult(
            all(flags.values()),
            flags,
            {
                "depth_m": self.depth,
                "peak_force_n": self.peak,
                "impact_speed_mps": self.impact_speed,
                "function_part_force_share": self.fn_force / total if total > 0 else float("nan"),
            },
        )
