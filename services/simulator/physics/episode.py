"""One physics episode: a scene-kit scene rebuilt as rigid bodies, a plan executed on it, the task checked.

The plan is the planner's output as returned (``PlanOutput.to_dict()``, world frame). The tool and target
are named by category (scene-kit objects have distinct categories); the parts the check looks at are given
by name (the caller passes the task table's truth for the target, and the parts the plan grasped and acted
with for the tool). Everything an episode builds is released when it returns.
"""

from __future__ import annotations

import gc
import time

from services.common.episodes import failed_episode
from services.common.errors import InvalidInputError
from services.simulator.config import PhysicsSettings
from services.simulator.objects import get_category
from services.simulator.physics.execute import execute
from services.simulator.physics.tasks import TaskContext, TaskThresholds, get_task_check
from services.simulator.physics.world import PhysicsWorld
from services.simulator.scene import Scene


def _part(mesh, name: str | None) -> int:
    return mesh.part_names.index(name) if name in mesh.part_names else -1


def run_episode(
    scene: Scene,
    plan: dict,
    tool: str,
    target: str,
    tool_function: str,
    tool_grasp: str,
    target_part: str,
    mode: str = "attached",
    settings: PhysicsSettings | None = None,
    thresholds: TaskThresholds | None = None,
    frames: bool = False,
) -> dict:
    """Execute ``plan`` on ``scene`` and check ``scene.task``. Returns ``success``, the task's ``flags`` and
    ``measures``, the ``execution`` (grasp check, slip, segments), ``mode``, ``thresholds`` and ``physics``
    settings, wall ``seconds`` and, with ``frames``, the key frames (every body's T_world at the end of each
    segment)."""
    t0 = time.perf_counter()
    s = settings or PhysicsSettings()
    th = thresholds or TaskThresholds()
    check = get_task_check(scene.task, th)
    world = PhysicsWorld(s)
    try:
        for o in scene.objects:
            cat = get_category(o.category)
            world.add_body(
                o.category, o.mesh, o.T_world_object, cat.density, s.material_friction(cat.material)
            )
        if tool not in world.bodies or target not in world.bodies:
            raise InvalidInputError("selection", f"{tool!r} or {target!r} is not an object of the scene")
        tb, gb = world.bodies[tool], world.bodies[target]
        ctx = TaskContext(
            tb, gb, _part(tb.mesh, tool_function), _part(tb.mesh, tool_grasp), _part(gb.mesh, target_part)
        )
        check.setup(world, ctx)
        ex = execute(world, tb, plan, mode, monitor=check.on_step)
        res = check.evaluate(world, ex)
        if ex.failure is not None:  # stopped early (grasp lost): the task cannot have succeeded
            res.success = False
        out = {
            "task": scene.task,
            "mode": mode,
            **res.to_dict(),
            "execution": ex.to_dict(),
            "thresholds": th.to_dict(),
            "physics": s.to_dict(),
            "seconds": round(time.perf_counter() - t0, 3),
        }
        if frames:
            out["key_frames"] = ex.key_frames
        return out
    finally:
        world.scene = None
        world.bodies.clear()
        del world
        gc.collect()


__all__ = ["failed_episode", "run_episode"]
