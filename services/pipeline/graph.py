"""The stage graph as data: order, queue, function (by import path), fan-out and condition of every stage.

Only this module knows the order (docs/architecture.md). Each stage function is ``fn(ctx, state, item) -> dict``
(JSON-safe; arrays go to the artifact store and the output carries their ids). A fan-out stage runs once per
item (``item`` is a string) and its items run in parallel; the others run once with ``item=None``.
Importing this module imports no service: executors resolve ``fn`` only where it runs.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from services.common.stage_io import (
    FeasibilityOut,
    PlanOut,
    SegmentObjectsOut,
    SegmentPartsOut,
    State,
    attempt_failure,
)
from services.common.vocab import QUEUES, REGIONS, ROLES

__all__ = [
    "ALL_ITEMS",
    "BY_NAME",
    "EPISODE_STAGES",
    "QUEUES",
    "STAGES",
    "Stage",
    "State",
    "finish_fn",
    "next_stage",
    "next_step",
    "resolve",
    "stages_for",
]


@dataclass(frozen=True)
class Stage:
    name: str
    queue: str
    fn: str  # "module:function"
    fanout: Callable[[State], list[str]] | None = None
    when: Callable[[State], bool] | None = None

    def resolve(self) -> Callable[..., dict]:
        return resolve(self.fn)

    def applies(self, state: State) -> bool:
        return self.when is None or self.when(state)


def _objects(state: State) -> list[str]:
    return list(SegmentObjectsOut.of(state).order)


def _regions(state: State) -> list[str]:
    return [k for k in REGIONS if k in SegmentPartsOut.of(state).regions]


def _wants_plan(state: State) -> bool:
    return bool(state.options.get("plan", True))


def _wants_simulation(state: State) -> bool:
    return _wants_plan(state) and bool(state.options.get("simulate", False))


def _plan_applies(state: State) -> bool:
    """Plan unless the check failed. On the last attempt a tool found ``unreachable`` is planned anyway:
    the check tries a few (grasp, variant) pairs, the planner's own search more. A tool with no grasp or
    without the shape the task needs is never planned."""
    out = FeasibilityOut.maybe(state)
    if out is None or out.feasible is not False:
        return _wants_plan(state)
    return _wants_plan(state) and out.code == "unreachable" and state.attempt >= max_attempts(state)


def max_attempts(state: State) -> int:
    """The closed loop's bound: ``options.attempts``, else the server's ``GROW2_SELECT_ATTEMPTS``."""
    n = state.options.get("attempts")
    if n is None:
        from services.common.settings import get_settings

        n = get_settings().select_attempts
    return max(1, int(n))


STAGES: tuple[Stage, ...] = (
    Stage("observe", "simulator", "services.simulator.stages:observe", when=lambda s: "scene" in s.request),
    Stage("enumerate", "reasoner", "services.reasoner.stages:enumerate_objects"),
    Stage("segment_objects", "segmenter", "services.segmenter.stages:segment_objects"),
    Stage("list_parts", "reasoner", "services.reasoner.stages:list_parts", fanout=_objects),
    Stage("select", "reasoner", "services.reasoner.stages:select"),
    Stage(
        "reconstruct", "reconstructor", "services.reconstructor.stages:reconstruct", fanout=lambda s: [*ROLES]
    ),
    Stage("register", "grounder", "services.grounder.stages:register_and_render", fanout=lambda s: [*ROLES]),
    Stage("segment_parts", "segmenter", "services.segmenter.stages:segment_parts"),
    Stage("fuse", "grounder", "services.grounder.stages:fuse", fanout=_regions),
    Stage("feasibility", "planner", "services.planner.stages:feasibility", when=_wants_plan),
    Stage("plan", "planner", "services.planner.stages:plan", when=_plan_applies),
    Stage("simulate", "simulator", "services.simulator.stages:simulate", when=_wants_simulation),
)
# A benchmark episode of a method that does not run the stage graph (oracle, random-tool, icp-oneshot):
# one task on the simulator queue (``services.benchmarks.episodes``); its output is the job's result.
EPISODE_STAGES: tuple[Stage, ...] = (Stage("episode", "simulator", "services.benchmarks.episodes:episode"),)
BY_NAME = {s.name: s for s in STAGES + EPISODE_STAGES}
FINISH_FN = "services.pipeline.result:assemble"
ALL_ITEMS = "*"  # Celery: the item of a task that runs every (missing) item of a fan-out, then continues
EPISODE_FINISH_FN = "services.benchmarks.episodes:result"


def stages_for(state: State) -> tuple[Stage, ...]:
    """The stage graph a job's request runs: a benchmark episode's, the grounding pipeline, or none for a
    benchmark (``services.pipeline.benchmark`` feeds its episodes as jobs of their own)."""
    if "benchmark" in state.request:
        return ()
    return EPISODE_STAGES if "episode" in state.request else STAGES


def finish_fn(state: State) -> str:
    """Import path of the function that turns a job's stored outputs into its result."""
    return EPISODE_FINISH_FN if "episode" in state.request else FINISH_FN


def next_stage(after: str | None, state: State) -> Stage | None:
    """The first stage after ``after`` (None: the first) whose condition holds, in ``state``'s attempt;
    None when done. The loop back to ``select`` is :func:`next_step`'s."""
    graph = stages_for(state)
    names = [s.name for s in graph]
    start = 0 if after is None else names.index(after) + 1
    for s in graph[start:]:
        if s.applies(state):
            return s
    return None


LOOP_BACK = "select"


def next_step(after: str | None, state: State) -> tuple[Stage, int] | None:
    """(stage, attempt) to run after ``after`` of ``state.attempt``; None when the job is done.

    The bounded loop: when this attempt's choice failed (its feasibility check or its motion plan) and fewer
    than :func:`max_attempts` were made, the next step is ``select`` of the next attempt, which sees every
    earlier attempt and its reason. A failed last attempt goes on (see ``_plan_applies``) and the result
    lists every attempt."""
    looped = after in ("feasibility", "plan") and attempt_failure(state) is not None
    if looped and state.attempt < max_attempts(state):
        return BY_NAME[LOOP_BACK], state.attempt + 1
    nxt = next_stage(after, state)
    return None if nxt is None else (nxt, state.attempt)


def _outcome(st: State) -> str:
    """How one attempt ended: failed, planned, checked (feasible, not planned) or chosen (nothing to check)."""
    if attempt_failure(st) is not None:
        return "failed"
    plan = PlanOut.maybe(st)
    if plan is not None and (plan.plan or {}).get("success"):
        return "planned"
    f = FeasibilityOut.maybe(st)
    return "checked" if f is not None and f.feasible else "chosen"


def attempts(state: State) -> list[dict]:
    """Every attempt up to ``state``'s: its choice, how it ended and why (``result.selection.attempts``)."""
    out = []
    for st in state.attempt_states():
        sel = st.outputs.get("select", {}).get("selection")
        if sel is None:
            continue
        failed, f = attempt_failure(st), FeasibilityOut.maybe(st)
        out.append(
            {
                "attempt": st.attempt,
                **{k: sel.get(k) for k in ("tool", "grasp_part", "function_part", "target")},
                "outcome": _outcome(st),
                **(failed or {}),
                **({} if f is None else {"checks": f.checks}),
            }
        )
    return out


def resolve(path: str) -> Callable[..., Any]:
    """``"module:attr"`` → the object (imports the module)."""
    mod, _, attr = path.partition(":")
    return getattr(importlib.import_module(mod), attr)
