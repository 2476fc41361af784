"""The final result of a job, assembled from its stage outputs (wire schema: ``common.schemas.GroundResult``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from services.common.observation import observation_record
from services.common.vocab import REGIONS
from services.pipeline.graph import State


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
    outs = state.outputs
    opts = state.options
    n_sample = int(opts.get("points_per_region", 256))
    want_masks = bool(opts.get("masks", True))
    warnings: list[str] = []
    for key in outs:
        warnings += outs[key].get("warnings", []) if isinstance(outs[key], dict) else []
    sel_out = outs["select"]
    seg = outs["segment_objects"]
    parts = state.items("list_parts")
    objects = {}
    for name in seg["order"]:
        o = dict(seg["objects"][name])
        if not want_masks:
            o.pop("rle")
        objects[name] = {"parts": parts.get(name, {}).get("parts", []), **o}
    regions = {}
    for key, r in state.items("fuse").items():
        arrays = ctx.artifacts.get_arrays(r["data"])
        entry = {k: v for k, v in r.items() if k not in ("data", "ply_camera", "ply_world")}
        entry["sample_camera"] = _sample(arrays["points"], n_sample)
        if "points_world" in arrays:
            entry["sample_world"] = _sample(arrays["points_world"], n_sample)
        entry["artifacts"] = {k: r[k] for k in ("data", "ply_camera", "ply_world") if k in r}
        regions[key] = entry
    regions = {k: regions[k] for k in REGIONS if k in regions}
    reg = state.items("register")
    recon = state.items("reconstruct")
    registration = {role: {"object": r["object"], **r["registration"]} for role, r in reg.items()}
    meshes = {
        role: {
            "object": r["object"],
            "backend": recon[role]["backend"],
            "faces": recon[role]["faces"],
            "ply": r["mesh_ply"],
            "glb": r["mesh_glb"],
        }
        for role, r in reg.items()
    }
    plan = outs.get("plan", {}).get("plan")
    backends = {
        "reasoner": sel_out["backend"],
        "objects": outs["enumerate"]["backend"],
        "segmenter": seg["backend"],
        "part_masks": outs["segment_parts"]["backend"],
        "reconstructor": ", ".join(sorted({r["backend"] for r in recon.values()})),
    }
    fallback = {
        k: seg["fallback"].get(k, 0) + outs["segment_parts"]["fallback"].get(k, 0)
        for k in ("fired", "recovered")
    }
    result = {
        "instruction": sel_out["instruction"],
        "selection": sel_out["selection"],
        "objects": objects,
        "regions": regions,
        "registration": registration,
        "meshes": meshes,
        "plan": plan,
        "timings": stage_timings(events),
        "backends": backends,
        "box_fallback": fallback,
        "warnings": warnings,
        "observation": observation_record(state),
    }
    if "observe" in outs:
        result["answer_key"] = outs["observe"]["answer_key"]
    return result
