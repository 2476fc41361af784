"""Planner skills: one module per task type, each registering its key-pose function by name with
:func:`skill`. The planner's task list is ``SKILLS``' keys (a test keeps them equal to
``common.vocab.PLANNED_TASKS``); adding a task is adding a module here (every module of this package is
imported on first use).

A skill is ``fn(SkillInput) -> KeyPosePlan``: object-level key poses (rigid motions of the tool, world
frame) computed from the three affordance regions; see :mod:`services.planner.skills.base`.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable

import numpy as np
import trimesh

from services.common.errors import InvalidInputError
from services.planner.config import KeyPoseSettings
from services.planner.skills.base import KeyPose, KeyPosePlan, RegionGeometry, SkillInput

Skill = Callable[[SkillInput], KeyPosePlan]
_REGISTRY: dict[str, Skill] = {}


def skill(task: str) -> Callable[[Skill], Skill]:
    """Register ``fn`` as the key-pose function of ``task``."""

    def register(fn: Skill) -> Skill:
        if task in _REGISTRY and _REGISTRY[task] is not fn:
            raise ValueError(f"skill {task!r} registered twice")
        _REGISTRY[task] = fn
        return fn

    return register


_loaded = False


def skills() -> dict[str, Skill]:
    """Task name → skill, every skill module of this package imported (once)."""
    global _loaded
    if not _loaded:
        for m in pkgutil.iter_modules(__path__):
            if m.name != "base":
                importlib.import_module(f"{__name__}.{m.name}")
        _loaded = True
    return _REGISTRY


def key_poses(
    task: str,
    tool_grasp: RegionGeometry,
    tool_fn: RegionGeometry,
    target_fn: RegionGeometry,
    settings: KeyPoseSettings | None = None,
    variant: int = 0,
    sweep_direction: np.ndarray | None = None,
    tool_points: np.ndarray | None = None,
    obstacle_points: np.ndarray | None = None,
    target_mesh: trimesh.Trimesh | None = None,
) -> KeyPosePlan:
    """Key poses for ``task`` (one of ``skills()``); ``tool_points`` (N, 3) world points of the whole tool
    let sweeping keep it above the table, ``obstacle_points`` (M, 3, the other objects) above what lies
    low in its path, and ``target_mesh`` (the whole target, world frame) where a socket opens."""
    table = skills()
    if task not in table:
        raise InvalidInputError(
            "task", f"no key poses for task {task!r}; planned tasks: {', '.join(sorted(table))}"
        )
    inp = SkillInput(
        tool_grasp,
        tool_fn,
        target_fn,
        settings or KeyPoseSettings(),
        variant,
        sweep_direction,
        tool_points,
        obstacle_points,
        target_mesh,
    )
    return table[task](inp)


__all__ = ["KeyPose", "KeyPosePlan", "RegionGeometry", "SkillInput", "key_poses", "skill", "skills"]
