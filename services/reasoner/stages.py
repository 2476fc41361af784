"""The reasoner service's stages: name the objects, list each object's parts (fan-out), select tool and
parts. Thin shells over the :class:`~services.reasoner.backends.base.Reasoner` the settings pick (a VLM,
every answer validated and re-asked, or the offline knowledge reasoner)."""

from __future__ import annotations

from services.common.errors import InvalidInputError
from services.common.observation import load_observation
from services.common.stage_io import (
    EnumerateOut,
    ListPartsOut,
    ObserveOut,
    SegmentObjectsOut,
    SelectionRecord,
    SelectOut,
    State,
    previous_attempts,
)
from services.common.vocab import coarse_task
from services.reasoner.backends.base import Reasoner
from services.reasoner.config import ReasonerSettings
from services.reasoner.parsing import Rejected


def _reasoner(ctx) -> tuple[ReasonerSettings, Reasoner]:
    cfg = ReasonerSettings()
    return cfg, ctx.cached(f"reasoner:{cfg.model_dump_json()}", cfg.build)


def warm(ctx) -> str:
    """Load the backend at worker start; returns its label."""
    cfg, r = _reasoner(ctx)
    r.warm()
    return cfg.label


def capabilities() -> dict[str, bool]:
    """What this worker's backend can do: ``name_objects`` in an uploaded image (a VLM), or only in
    scene-kit scenes (the knowledge reasoner reads the scene's labels)."""
    return {"name_objects": ReasonerSettings().is_vlm}


def enumerate_objects(ctx, state: State, item: str | None) -> dict:
    """RGB → object names (unique, in the backend's order), or the client's names."""
    obs = load_observation(ctx.artifacts, state)
    if obs.record.objects is not None:  # the client named them (observation.objects)
        return EnumerateOut(names=list(obs.record.objects.names), backend="client").dump()
    _, r = _reasoner(ctx)
    names = r.enumerate_objects(obs, seed=state.seed)
    return EnumerateOut(names=list(dict.fromkeys(names)), backend=r.objects_label).dump()


def list_parts(ctx, state: State, item: str | None) -> dict:
    """One object (``item`` = its name) → part names (the client's, when it listed them)."""
    obs = load_observation(ctx.artifacts, state)
    given = obs.record.objects
    if given is not None and item in given.parts:  # the client listed them
        return ListPartsOut(parts=list(given.parts[item])).dump()
    _, r = _reasoner(ctx)
    return ListPartsOut(parts=r.list_parts(obs, item, seed=state.seed)).dump()


def select(ctx, state: State, item: str | None) -> dict:
    """Instruction + object → parts dictionary → selection (tool, target, p_G, p_A, p_B, task type)."""
    cfg, r = _reasoner(ctx)
    instruction = state.request.get("instruction") or ObserveOut.of(state).instruction
    parts = {name: out.parts for name, out in ListPartsOut.items(state).items()}
    order = [n for n in SegmentObjectsOut.of(state).order if n in parts]
    if len(order) < 2:
        raise InvalidInputError("observation", f"need a tool and a target, found objects {order}")
    rejected = [
        Rejected(
            **{k: getattr(SelectOut.of(st).selection, k) for k in ("tool", "grasp_part", "function_part")},
            code=why.get("code"),
            reason=why.get("reason"),
        )
        for st, why in previous_attempts(state)
    ]
    try:
        sel = r.select(
            load_observation(ctx.artifacts, state),
            instruction,
            {n: parts[n] for n in order},
            rejected,
            task_type=state.request.get("task_type"),
            seed=state.seed,
        )
    except Exception as exc:
        if not rejected:
            raise
        tried = "; ".join(f"attempt {k}: {x.tool} ({x.reason or x.code})" for k, x in enumerate(rejected, 1))
        raise InvalidInputError("selection", f"no other tool to try after {tried} ({exc})") from exc
    record = SelectionRecord(**sel.model_dump())
    warnings = []
    if sel.grasp_part == sel.function_part:
        n = len(parts.get(sel.tool, []))
        why = "has one part" if n <= 1 else f"is held and used by the same part ({n} parts listed)"
        warnings.append(
            f"the {sel.tool} {why}: tool_grasp and tool_function are the same region ({sel.grasp_part!r})"
        )
    hint = state.request.get("task_type")
    if hint and coarse_task(hint) != sel.task_type:
        warnings.append(f"task type {hint!r} given by the client overrides the reasoner's {sel.task_type!r}")
        record.task_type = coarse_task(hint)
    return SelectOut(selection=record, instruction=instruction, backend=cfg.label, warnings=warnings).dump()
