"""Task checks, one module per task type, registered by name with :func:`task`. Each is a class with
``setup(world, ctx)`` (before the robot moves: e.g. the nail's joint), ``on_step(world, segment)`` (every
physics step: contacts, measures) and ``evaluate(world, execution) -> TaskResult``. Docstrings say, for each:
description, randomisation, success conditions. Thresholds are named fields of ``TaskThresholds``.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable

from services.common.errors import InvalidInputError
from services.simulator.physics.tasks.base import TaskCheck, TaskContext, TaskResult, TaskThresholds

_REGISTRY: dict[str, type[TaskCheck]] = {}
_loaded = False


def task(name: str) -> Callable[[type[TaskCheck]], type[TaskCheck]]:
    """Register a task check class under ``name``."""

    def register(cls: type[TaskCheck]) -> type[TaskCheck]:
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ValueError(f"task {name!r} registered twice")
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return register


def tasks() -> dict[str, type[TaskCheck]]:
    """Task name → check class, every module of this package imported (once)."""
    global _loaded
    if not _loaded:
        for m in pkgutil.iter_modules(__path__):
            if m.name != "base":
                importlib.import_module(f"{__name__}.{m.name}")
        _loaded = True
    return _REGISTRY


def get_task_check(name: str, thresholds: TaskThresholds | None = None) -> TaskCheck:
    table = tasks()
    if name not in table:
        raise InvalidInputError("task", f"no physics check for {name!r}; checks exist for {sorted(table)}")
    return table[name](thresholds or TaskThresholds())


__all__ = ["TaskCheck", "TaskContext", "TaskResult", "TaskThresholds", "get_task_check", "task", "tasks"]
