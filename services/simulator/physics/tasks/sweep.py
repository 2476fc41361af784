"""Sweep.

Description: push the target along the table in the commanded direction (default +y, the robot's left) by
the commanded distance (the planner's ``sweep_distance``), with the tool's flat function part.

Randomisation: the scene kit's; the direction and distance are the planner's settings.

Success: the target (its centre of mass: a ball's frame origin lies on its surface and rolls round with it)
moved along the direction by at least ``sweep_min_fraction`` of the distance, ended
within ``sweep_max_error`` of where the distance would put it, stayed on the table (its lowest point rose
by less than ``sweep_max_lift``), and the function part carried most of the pushing force.
"""

from __future__ import annotations

import numpy as np

from services.simulator.physics.tasks import task
from services.simulator.physics.tasks.base import TaskCheck, TaskContext, TaskResult
from services.simulator.physics.world import PhysicsWorld


@task("sweep")
class Sweep(TaskCheck):
    def setup(self, world: PhysicsWorld, ctx: TaskContext) -> None:
        super().setup(world, ctx)
        self.p0 = None
        self.fn_force, self.other_force = 0.0, 0.0

    def on_step(self, world: PhysicsWorld, segment: str) -> None:
        ctx = self.ctx
        if self.p0 is None:
            self.p0 = ctx.target.centre.copy()
            self.low0 = float(ctx.target.world_points()[:, 2].min())
        for c in world.contacts(ctx.tool, ctx.target):
            if c.part_a == ctx.tool_function:
                self.fn_force += c.force
            else:
                self.other_force += c.force

    def evaluate(self, world: PhysicsWorld, execution) -> TaskResult:
        ctx, th = self.ctx, self.th
        p1 = ctx.target.centre
        p0 = self.p0 if self.p0 is not None else p1
        d = ctx.sweep_direction / np.linalg.norm(ctx.sweep_direction)
        along = float((p1 - p0) @ d)
        goal = p0 + ctx.sweep_distance * d
        err = float(np.linalg.norm((p1 - goal)[:2]))
        lift = float(ctx.target.world_points()[:, 2].min()) - getattr(self, "low0", 0.0)
        total = self.fn_force + self.other_force
        share = self.fn_force / total if total > 0 else 0.0
        flags = {
            "moved_along": along >= th.sweep_min_fraction * ctx.sweep_distance,
            "close_to_goal": err <= th.sweep_max_error,
            "on_table": lift < th.sweep_max_lift,
            "pushed_by_function_part": share >= 0.5,
        }
        return TaskResult(
            all(flags.values()),
            flags,
            {"moved_along_m": along, "goal_error_m": err, "lift_m": lift, "function_part_force_share": share},
        )
