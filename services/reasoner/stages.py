"""The reasoner service's stages: name the objects, list each object's parts (fan-out), select tool and
parts. A VLM backend answers from the image (every answer validated, re-asked, or the job fails with the
reasons); the knowledge reasoner takes the scene kit's object names and selects from its own tables and the
observed geometry."""

from __future__ import annotations

import numpy as np

from services.common.errors import InvalidInputError
from services.common.images import png_bytes
from services.common.observation import load_observation, observation_record, truth
from services.reasoner.config import ReasonerSettings


def settings() -> ReasonerSettings:
    return ReasonerSettings()


def _vlm(ctx):
    cfg = settings()
    return cfg, ctx.cached(f"reasoner:{cfg.model_dump_json()}", cfg.build)


def warm(ctx) -> str:
    """Load the model at worker start (the knowledge reasoner: its sentence-embedding model); returns the
    backend's label."""
    cfg, vlm = _vlm(ctx)
    if vlm is None:
        from services.reasoner.knowledge import _embedder

        _embedder()
    return cfg.label


def enumerate_objects(ctx, state, item: str | None) -> dict:
    """RGB → object names (unique, in the VLM's order)."""
    cfg, vlm = _vlm(ctx)
    if vlm is None:
        t = truth(state)
        if t is None:
            raise InvalidInputError(
                "observation", "the knowledge reasoner cannot name objects in an image: configure a VLM"
            )
        return {"names": [o["name"] for o in t["objects"]], "backend": "oracle (scene labels)"}
    from services.reasoner.core import enumerate_objects as ask

    data, _ = ctx.artifacts.get(observation_record(state)["rgb_png"])
    names = list(dict.fromkeys(ask(vlm, data, cfg.max_reasks)))
    return {"names": names, "backend": cfg.label}


def _crop_png(rgb: np.ndarray, mask: np.ndarray, pad: int = 8) -> bytes:
    """PNG of the mask's bounding box (+ ``pad`` pixels) in ``rgb``: the part-listing prompt's image."""
    ys, xs = np.nonzero(mask)
    y0, y1 = max(0, ys.min() - pad), min(rgb.shape[0], ys.max() + pad + 1)
    x0, x1 = max(0, xs.min() - pad), min(rgb.shape[1], xs.max() + pad + 1)
    return png_bytes(rgb[y0:y1, x0:x1])


def list_parts(ctx, state, item: str | None) -> dict:
    """One object (``item`` = its name) → part names."""
    cfg, vlm = _vlm(ctx)
    if vlm is None:
        from services.reasoner.knowledge import list_parts as lexicon

        return {"parts": lexicon(item)}
    from services.reasoner.core import list_parts as ask

    obs = load_observation(ctx.artifacts, state)
    seg = state.out("segment_objects")
    masks = ctx.artifacts.get_arrays(seg["masks"])["masks"]
    mask = masks[seg["order"].index(item)]
    return {"parts": ask(vlm, _crop_png(obs.rgb, mask), item, cfg.max_reasks)}


def select(ctx, state, item: str | None) -> dict:
    """Instruction + object → parts dictionary → selection (tool, target, p_G, p_A, p_B, task type)."""
    cfg, vlm = _vlm(ctx)
    instruction = state.request.get("instruction") or state.out("observe")["instruction"]
    parts = {name: out["parts"] for name, out in state.items("list_parts").items()}
    seg = state.out("segment_objects")
    order = [n for n in seg["order"] if n in parts]
    if len(order) < 2:
        raise InvalidInputError("observation", f"need a tool and a target, found objects {order}")
    if vlm is None:
        from services.common.geometry import point_map, point_normals
        from services.reasoner.knowledge import Candidate
        from services.reasoner.knowledge import select as choose

        obs = load_observation(ctx.artifacts, state)
        pm = point_map(obs.depth, obs.intrinsics)
        nrm = point_normals(pm)
        masks = ctx.artifacts.get_arrays(seg["masks"])["masks"]
        by_name = dict(zip(seg["order"], masks, strict=True))
        cands = [Candidate(n, parts[n], pm[by_name[n]], nrm[by_name[n]]) for n in order]
        sel = choose(instruction, cands)
    else:
        from services.reasoner.core import select_tool

        data, _ = ctx.artifacts.get(observation_record(state)["rgb_png"])
        sel = select_tool(vlm, data, instruction, {n: parts[n] for n in order}, cfg.max_reasks)
    out = {"selection": sel.model_dump(), "instruction": instruction, "backend": cfg.label, "warnings": []}
    hint = state.request.get("task_type")
    if hint and hint != sel.task_type:
        out["warnings"].append(
            f"task type {hint!r} given by the client overrides the reasoner's {sel.task_type!r}"
        )
        out["selection"]["task_type"] = hint
    return out
