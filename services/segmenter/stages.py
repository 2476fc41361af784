"""The segmenter service's stages: one mask per named object, then the selected parts in every rendered
view (all views × parts in one batched call, VLM boxes where text finds nothing)."""

from __future__ import annotations

import numpy as np

from services.common.errors import InvalidInputError
from services.common.observation import load_observation, rle_encode, truth
from services.pipeline.graph import REGIONS
from services.segmenter.backends.base import Instance
from services.segmenter.config import SegmenterSettings


def _sam3(ctx):
    cfg = SegmenterSettings()
    return cfg, ctx.cached(f"segmenter:{cfg.model_dump_json()}", cfg.build)


def _ask_boxes(ctx):
    """The reasoner's VLM box answer, when that VLM has one (local Qwen3-VL)."""
    from services.reasoner.stages import _vlm

    _, vlm = _vlm(ctx)
    return getattr(vlm, "ask_boxes", None)


def warm(ctx) -> None:
    _sam3(ctx)


def _best(instances: list[Instance], threshold: float) -> Instance | None:
    good = [i for i in instances if i.score >= threshold]
    return max(good, key=lambda i: i.score) if good else None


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
        out = sam.segment([obs.rgb] * len(names), list(names))
        ask = _ask_boxes(ctx) if cfg.fallback else None
        for name, insts in zip(names, out, strict=True):
            best = _best(insts, cfg.score_threshold)
            if best is None and ask is not None:
                from services.segmenter.fallback import FallbackStats, segment_with_fallback

                st = FallbackStats()
                best = _best(segment_with_fallback(sam, [obs.rgb], name, ask, cfg.score_threshold, st)[0], 0)
                fallback["fired"] += st.fired
                fallback["recovered"] += st.recovered
            if best is not None:
                found[name] = (best.mask, best.score)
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


def _oracle_part_masks(ctx, state, role: str, name: str, part: str, views: dict) -> np.ndarray | None:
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
    label = res.hit if whole else res.part == o["parts"].index(part) + 1
    return label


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
            lab = _oracle_part_masks(ctx, state, role, name, part, reg[role])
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
        out = sam.segment(images, prompts)  # all views × parts in one batched call
        ask = _ask_boxes(ctx) if cfg.fallback else None
        for key in specs:
            role = specs[key][0]
            masks[key] = np.zeros(views[role]["triangle"].shape, bool)
        missing = []
        for (key, k), insts, img, prompt in zip(owner, out, images, prompts, strict=True):
            good = [i for i in insts if i.score >= cfg.score_threshold]
            if good:
                masks[key][k] = np.logical_or.reduce([i.mask for i in good])
            else:
                missing.append((key, k, img, prompt))
        if ask is not None and missing:
            boxes = [ask(img, prompt) for _, _, img, prompt in missing]
            fallback["fired"] = len(missing)
            asked = [(m, b) for m, b in zip(missing, boxes, strict=True) if b]
            if asked:
                second = sam.segment(
                    [m[2] for m, _ in asked], [m[3] for m, _ in asked], [b for _, b in asked]
                )
                for ((key, k, _, _), _), insts in zip(asked, second, strict=True):
                    good = [i for i in insts if i.score >= cfg.score_threshold]
                    if good:
                        masks[key][k] = np.logical_or.reduce([i.mask for i in good])
                        fallback["recovered"] += 1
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
