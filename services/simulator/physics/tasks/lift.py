"""Lift.

Description: put the tool's thin function part under or into the target's handle (its function part) and
lift the target, without the fingers touching it.

Randomisation: the scene kit's.

Success: the target's lowest point rose by at least ``lift_min_height`` and stayed that high for at least
``lift_min_duration`` (consecutive), the tool's function part was in contact with the target, and no finger
touched the target. A touch is a contact that pushes or whose shapes are at most ``touch_max_separation``
apart: PhysX also lists shapes 1-2 cm apart (within its contact offset) as contacts, with zero force, and
a finger passing 2 cm from a mug's handle had counted as touching it.
"""

from __future__ import annotations

from services.common.robot import FINGER_LINKS
from services.simulator.physics.tasks import task
from services.simulator.physics.tasks.base import TaskCheck, TaskContext, TaskResult
from services.simulator.physics.world import PhysicsWorld


@task("lift")
class Lift(TaskCheck):
    def setup(self, world: PhysicsWorld, ctx: TaskContext) -> None:
        super().setup(world, ctx)
        self.low0 = None
        self.up_time, self.best_up_time, self.max_rise = 0.0, 0.0, 0.0
        self.fn_contact, self.finger_contact = False, False

    def on_step(self, world: PhysicsWorld, segment: str) -> None:
        ctx, th, dt = self.ctx, self.th, world.settings.timestep
        low = float(ctx.target.world_points()[:, 2].min())
        if self.low0 is None:
            self.low0 = low
        rise = low - self.low0
        self.max_rise = max(self.max_rise, rise)
        self.up_time = self.up_time + dt if rise >= th.lift_min_height else 0.0
        self.best_up_time = max(self.best_up_time, self.up_time)
        tol = th.touch_max_separation  # a pair within the contact offset but apart is no touch
        if not self.fn_contact:
            self.fn_contact = any(
                c.part_a == ctx.tool_function and c.touches(tol) for c in world.contacts(ctx.tool, ctx.target)
            )
        if not self.finger_contact:
            self.finger_contact = any(
                c.touches(tol) for link in FINGER_LINKS for c in world.contacts(ctx.target, link)
            )

    def evaluate(self, world: PhysicsWorld, execution) -> TaskResult:
        th = self.th
        flags = {
            "lifted": self.max_rise >= th.lift_min_height,
            "stayed_up": self.best_up_time >= th.lift_min_duration,
            "function_part_in_contact": self.fn_contact,
            "no_finger_contact": not self.finger_contact,
        }
        return TaskResult(
            all(flags.values()), flags, {"max_rise_m": self.max_rise, "time_up_s": self.best_up_time}
        )
