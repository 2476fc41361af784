"""The segmenter service's stages: one mask per named object, then the selected parts in every rendered
view (all views × parts in one batched call, VLM boxes where text finds nothing)."""

from __future__ import annotations

import numpy as np

from services.common.errors import InvalidInputError
from services.common.observation import load_observation, rle_encode, truth
from services.common.vocab import REGIONS
from services.segmenter.config import SegmenterSettings
from services.segmenter.fallback import FallbackStats, segment_with_fallback


def _sam3(ctx):
    cfg = SegmenterSettings()
    return cfg, ctx.cached(f"segmenter:{cfg.model_dump_json()}", cfg.build)


def _ask_boxes(ctx):
    """The reasoner's VLM box answer, when that VLM has one (local Qwen3-VL)."""
    from services.reasoner.stages import _vlm

    _, vlm = _vlm(ctx)
    return getattr(vlm, "ask_boxes", None)


def warm(ctx) -> str:
    """Load SAM3 at worker start (nothing for the oracle); returns the backend's label."""
    cfg, _ = _sam3(ctx)
    return cfg.label


def segment_objects(ctx, state, item: str | None) -> dict:
    """Object names → one (H, W) mask each; objects not found are dropped with a warning."""
    cfg, sam = _sam3(ctx)
    names = state.out("enumerate")["names"]
    obs = load_observation(ctx.artifacts, state)
    warnings: list[str] = []
    found: dict[str, tuple[np.ndarray, float]] = {}
    fallback = {"fired": 0, "recovered": 0}
    if sam is None:
        t = truth(state)
        if t is None:
            raise InvalidInputError("observation", "the oracle segmenter needs a scene-kit scene")
        inst = ctx.artifacts.get_arrays(t["labels"])["instance"]
        for o in t["objects"]:
            m = inst == o["instance_id"]
            if m.any() and o["name"] in names:
                found.setdefault(o["name"], (m, 1.0))
    else:
        st = FallbackStats()
        ask = _ask_boxes(ctx) if cfg.fallback else None
        out = segment_with_fallback(sam, [obs.rgb] * len(names), list(names), ask, cfg.score_threshold, st)
        for name, good in zip(names, out, strict=True):
            if good:
                best = max(good, key=lambda i: i.score)
                found[name] = (best.mask, best.score)
        fallback = {"fired": st.fired, "recovered": st.recovered}
    for n in names:
        if n not in found:
            warnings.append(f"no mask for {n!r}; it is not a candidate")
    order = [n for n in names if n in found]
    if not order:
        raise InvalidInputError("observation", f"none of the named objects {names} could be segmented")
    masks = np.stack([found[n][0] for n in order])
    objects = {}
    for n, m in zip(order, masks, strict=True):
        ys, xs = np.nonzero(m)
        objects[n] = {
            "score": found[n][1],
            "pixels": int(m.sum()),
            "box": [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1],
            "rle": rle_encode(m),
        }
    return {
        "order": order,
        "objects": objects,
        "masks": ctx.artifacts.put_arrays(masks=masks),
        "backend": cfg.label,
        "fallback": fallback,
        "warnings": warnings,
    }


def region_specs(selection: dict) -> dict[str, tuple[str, str, str]]:
    """Region key → (role, object name, part name)."""
    s = selection
    return {
        "tool_grasp": ("tool", s["tool"], s["grasp_part"]),
        "tool_function": ("tool", s["tool"], s["function_part"]),
        "target_function": ("target", s["target"], s["target_part"]),
    }


def _oracle_part_masks(ctx, state, name: str, part: str, views: dict) -> np.ndarray | None:
    """The object's true part labels rendered at the view poses (camera frame), where the grounded mesh is
    seen. None when the scene's labels have no such part."""
    from services.common.camera import Intrinsics
    from services.common.render import RaycastRenderer, RenderMesh

    t = truth(state)
    k = next(i for i, o in enumerate(t["objects"]) if o["name"] == name)
    o = t["objects"][k]
    whole = part == name
    if not whole and part not in o["parts"]:
        return None
    m = ctx.artifacts.get_arrays(t["meshes"])
    r = RaycastRenderer([RenderMesh(m[f"v{k}"], m[f"f{k}"], 1, None, m[f"p{k}"] + 1)])
    res = r.render(Intrinsics(**views["intrinsics"]), [np.asarray(p) for p in views["poses"]])
    return res.hit if whole else res.part == o["parts"].index(part) + 1


def segment_parts(ctx, state, item: str | None) -> dict:
    """The three selected parts in every view of their object: (K, H, W) masks per region."""
    cfg, sam = _sam3(ctx)
    sel = state.out("select")["selection"]
    specs = region_specs(sel)
    reg = state.items("register")
    warnings: list[str] = []
    views = {role: ctx.artifacts.get_arrays(reg[role]["views"]) for role in ("tool", "target")}
    masks: dict[str, np.ndarray] = {}
    fallback = {"fired": 0, "recovered": 0}
    if sam is None:
        if truth(state) is None:
            raise InvalidInputError("observation", "the oracle segmenter needs a scene-kit scene")
        for key, (role, name, part) in specs.items():
            lab = _oracle_part_masks(ctx, state, name, part, reg[role])
            if lab is None:
                warnings.append(f"{key}: {name} has no part {part!r} in the scene's labels")
                continue
            masks[key] = lab & (views[role]["triangle"] >= 0)
    else:
        images, prompts, owner = [], [], []
        for key, (role, name, part) in specs.items():
            prompt = name if part == name else f"{name} {part}"
            for k, img in enumerate(views[role]["rgb"]):
                images.append(img)
                prompts.append(prompt)
                owner.append((key, k))
            masks[key] = np.zeros(views[role]["triangle"].shape, bool)
        # All views × parts in one batched call; VLM boxes for the images where text finds nothing.
        st = FallbackStats()
        ask = _ask_boxes(ctx) if cfg.fallback else None
        out = segment_with_fallback(sam, images, prompts, ask, cfg.score_threshold, st)
        for (key, k), good in zip(owner, out, strict=True):
            if good:
                masks[key][k] = np.logical_or.reduce([i.mask for i in good])
        fallback = {"fired": st.fired, "recovered": st.recovered}
        for key in list(masks):
            role = specs[key][0]
            masks[key] &= views[role]["triangle"] >= 0
            if not masks[key].any():
                warnings.append(f"{key}: {specs[key][2]!r} found in no view")
                del masks[key]
    regions = {
        key: {
            "role": specs[key][0],
            "object": specs[key][1],
            "part": specs[key][2],
            "masks": ctx.artifacts.put_arrays(masks=masks[key]),
            "views_with_mask": int(masks[key].any(axis=(1, 2)).sum()),
        }
        for key in REGIONS
        if key in masks
    }
    return {"regions": regions, "backend": cfg.label, "fallback": fallback, "warnings": warnings}
