"""The final result of a job, assembled from its stage outputs (wire schema: ``common.schemas.GroundResult``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from services.common.geometry import pose_out
from services.common.observation import observation_record
from services.common.schemas import FRAMES
from services.common.stage_io import (
    EnumerateOut,
    FuseOut,
    ListPartsOut,
    ObserveOut,
    PlanOut,
    ReconstructOut,
    RegisterOut,
    SegmentObjectsOut,
    SegmentPartsOut,
    SelectOut,
    SimulateOut,
    State,
)
from services.common.vocab import REGIONS
from services.pipeline.graph import attempts


def stage_timings(events: list[dict]) -> dict[str, float]:
    """Per stage, wall seconds from its first start to its last end (fan-out items overlap)."""
    first: dict[str, float] = {}
    last: dict[str, float] = {}
    for e in events:
        if e["type"] == "stage_start":
            first.setdefault(e["stage"], e["time"])
        elif e["type"] == "stage_end":
            last[e["stage"]] = e["time"]
    return {s: round(last[s] - first[s], 6) for s in last if s in first}


def _sample(a: np.ndarray, n: int) -> list:
    if len(a) <= n:
        return a.tolist()
    return a[np.linspace(0, len(a) - 1, n).round().astype(int)].tolist()


def assemble(ctx, state: State, events: list[dict]) -> dict[str, Any]:
    """Everything the client asked for; arrays beyond a point sample stay artifacts (ids in the result)."""
    opts = state.options
    n_sample = int(opts.get("points_per_region", 256))
    want_masks = bool(opts.get("masks", True))
    warnings: list[str] = []
    for key in state.outputs:  # in the order the outputs were stored
        out = state.outputs[key]
        warnings += out.get("warnings", []) if isinstance(out, dict) else []
    sel = SelectOut.of(state)
    seg = SegmentObjectsOut.of(state)
    parts = ListPartsOut.items(state)
    seg_parts = SegmentPartsOut.of(state)
    objects = {}
    for name in seg.order:
        o = seg.objects[name].model_dump(mode="json")
        if not want_masks:
            o.pop("rle")
        objects[name] = {"parts": parts[name].parts if name in parts else [], **o}
    regions = {}
    fused = FuseOut.items(state)
    for key in (k for k in REGIONS if k in fused):
        r = fused[key]
        arrays = ctx.artifacts.get_arrays(r.data)
        entry = r.model_dump(mode="json", exclude_unset=True, exclude={"data", "ply_camera", "ply_world"})
        entry["sample_camera"] = _sample(arrays["points"], n_sample)
        if "points_world" in arrays:
            entry["sample_world"] = _sample(arrays["points_world"], n_sample)
        entry["artifacts"] = {
            k: getattr(r, k) for k in ("data", "ply_camera", "ply_world") if getattr(r, k) is not None
        }
        regions[key] = entry
    reg = RegisterOut.items(state)
    recon = ReconstructOut.items(state)
    registration = {role: {"object": r.object, **r.registration} for role, r in reg.items()}
    meshes = {
        role: {
            "object": r.object,
            "backend": recon[role].backend,
            "faces": recon[role].faces,
            "ply": r.mesh_ply,
            "glb": r.mesh_glb,
            "ply_world": r.mesh_ply_world,
            "glb_world": r.mesh_glb_world,
        }
        for role, r in reg.items()
    }
    plan_out = PlanOut.maybe(state)
    backends = {
        "reasoner": sel.backend,
        "objects": EnumerateOut.of(state).backend,
        "segmenter": seg.backend,
        "part_masks": seg_parts.backend,
        "reconstructor": ", ".join(sorted({r.backend for r in recon.values()})),
    }
    fallback = {
        "fired": seg.fallback.fired + seg_parts.fallback.fired,
        "recovered": seg.fallback.recovered + seg_parts.fallback.recovered,
    }
    tried = attempts(state)
    for a in tried[:-1]:
        warnings.append(
            f"closed loop: attempt {a['attempt']} ({a['tool']}: grasp {a['grasp_part']}, function "
            f"{a['function_part']}) failed in {a.get('stage')}: {a.get('reason')}; re-selected"
        )
    result = {
        "instruction": sel.instruction,
        "selection": {**sel.selection.model_dump(mode="json"), "attempts": tried},
        "objects": objects,
        "regions": regions,
        "registration": registration,
        "meshes": meshes,
        "plan": None if plan_out is None else plan_out.plan,
        "timings": stage_timings(events),
        "backends": backends,
        "box_fallback": fallback,
        "warnings": warnings,
        "observation": _observation(state),
        "frames": FRAMES,
    }
    simulated = SimulateOut.maybe(state)
    if simulated is not None:
        result["simulation"] = simulated.simulation
    observed = ObserveOut.maybe(state)
    if observed is not None:
        result["answer_key"] = observed.answer_key
    return result


def _observation(state: State) -> dict:
    """The observation record, plus ``camera_pose`` (the camera in the base frame) when it has a pose."""
    rec = observation_record(state).model_dump(mode="json")
    if rec.get("T_world_camera") is not None:
        rec["camera_pose"] = pose_out(np.asarray(rec["T_world_camera"]), "base")
    return rec
