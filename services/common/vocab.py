"""The project's vocabulary, written once: task types, roles, region names, job statuses, queues.

Every module that needs one of these lists imports it from here (the wire schemas build their ``Literal``
types from it too), so adding a task type or a status is one edit.
"""

from __future__ import annotations

from typing import Literal

# The five tasks with key-pose definitions (paper appendix): the planner plans these and the reasoner maps
# every other instruction to "other".
PLANNED_TASKS: tuple[str, ...] = ("pound", "cut", "lift", "sweep", "pour")
TaskType = Literal["pound", "cut", "lift", "sweep", "pour", "other"]
TASK_TYPES: tuple[str, ...] = (*PLANNED_TASKS, "other")

# Task types of the scene kit's task table (scene requests name one of these).
SCENE_TASKS: tuple[str, ...] = (
    *PLANNED_TASKS,
    "scoop",
    "stir",
    "poke",
    "press",
    "spread",
    "pry",
)

# Every task type the reasoner knows (a request's ``task_type`` may name any of them; the unplanned ones
# steer the choice of tool and parts, and the selection reports them as "other").
KNOWN_TASKS: tuple[str, ...] = (*SCENE_TASKS, "other")
TaskHint = Literal[
    "pound", "cut", "lift", "sweep", "pour", "scoop", "stir", "poke", "press", "spread", "pry", "other"
]

# The two objects a selection names and the three regions grounded on them.
ROLES: tuple[str, ...] = ("tool", "target")
REGIONS: tuple[str, ...] = ("tool_grasp", "tool_function", "target_function")
REGION_ROLE: dict[str, str] = {"tool_grasp": "tool", "tool_function": "tool", "target_function": "target"}

# Job lifecycle.
JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]
FINAL: tuple[str, ...] = ("succeeded", "failed", "cancelled")
STATUSES: tuple[str, ...] = ("queued", "running", *FINAL)

# One Celery queue per service.
QUEUES: tuple[str, ...] = ("reasoner", "segmenter", "reconstructor", "grounder", "planner", "simulator")


def coarse_task(task: str) -> str:
    """A task type as the planner and the wire schema know it: itself if planned, else ``"other"``."""
    return task if task in PLANNED_TASKS else "other"


# The closed loop (select → … → feasibility → plan, back to select with the reason): these stages run once
# per attempt; attempt k > 1 stores its outputs as "<stage>@k" (and "<stage>@k/<item>").
LOOP_STAGES: tuple[str, ...] = (
    "select",
    "reconstruct",
    "register",
    "segment_parts",
    "fuse",
    "feasibility",
    "plan",
)


def attempt_key(stage: str, attempt: int = 1) -> str:
    """The stored name of ``stage`` in attempt ``attempt`` (1-based): plain for the first attempt and for
    stages outside the loop, ``"<stage>@<attempt>"`` otherwise."""
    return stage if attempt <= 1 or stage not in LOOP_STAGES else f"{stage}@{attempt}"


def split_key(key: str) -> tuple[str, int, str | None]:
    """A stored output key → (stage, attempt, item): ``"fuse@2/tool_grasp"`` → ("fuse", 2, "tool_grasp")."""
    head, _, item = key.partition("/")
    stage, _, n = head.partition("@")
    return stage, int(n) if n.isdigit() else 1, item or None
