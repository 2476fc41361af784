"""The segmenter service's stages: one mask per named object, then the selected parts in every rendered
view (all views × parts in one batched call, VLM boxes where text finds nothing). Thin shells over the
:class:`~services.segmenter.backends.base.SegmenterBackend` the settings pick."""

from __future__ import annotations

import numpy as np

from services.common.errors import InvalidInputError
from services.common.observation import load_observation, rle_encode
from services.common.stage_io import (
    EnumerateOut,
    FallbackCounts,
    ObjectEntry,
    PartMasks,
    RegisterOut,
    SegmentObjectsOut,
    SegmentPartsOut,
    SelectionRecord,
    SelectOut,
    State,
)
from services.common.vocab import REGION_ROLE, REGIONS
from services.segmenter.backends.base import SegmenterBackend, ViewGroup
from services.segmenter.config import BoxVLMSettings, SegmenterSettings
from services.segmenter.fallback import FallbackStats, segment_with_fallback


def _backend(ctx) -> tuple[SegmenterSettings, SegmenterBackend]:
    cfg = SegmenterSettings()
    return cfg, ctx.cached(f"segmenter:{cfg.model_dump_json()}", cfg.build)


def _ask_boxes(ctx, cfg: SegmenterSettings):
    """The box fallback's question (``ask(image, prompt) -> boxes``), when enabled and a VLM is configured."""
    if not cfg.fallback:
        return None
    vlm_cfg = BoxVLMSettings()
    vlm = ctx.cached(f"segmenter-vlm:{vlm_cfg.model_dump_json()}", vlm_cfg.build_chat)
    if vlm is None:
        return None
    from services.common.chat.boxes import ask_boxes

    return lambda image, part: ask_boxes(vlm, image, part)


def warm(ctx) -> str:
    """Load the segmenter (and the box fallback's VLM) at worker start; returns the backend's label."""
    cfg, seg = _backend(ctx)
    _ask_boxes(ctx, cfg)
    return seg.label


def capabilities() -> dict[str, bool]:
    """``segment_images``: this worker's backend segments uploaded images (not only scene-kit scenes)."""
    return {"segment_images": bool(SegmenterSettings().backend_class().serves_images)}


def segment_objects(ctx, state: State, item: str | None) -> dict:
    """Object names → one (H, W) mask each; objects not found are dropped with a warning."""
    cfg, backend = _backend(ctx)
    names = EnumerateOut.of(state).names
    obs = load_observation(ctx.artifacts, state)
    seg = backend.for_observation(obs)
    st = FallbackStats()
    out = segment_with_fallback(
        seg, [obs.rgb] * len(names), list(names), _ask_boxes(ctx, cfg), cfg.score_threshold, st
    )
    found: dict[str, tuple[np.ndarray, float]] = {}
    for name, good in zip(names, out, strict=True):
        if good:
            best = max(good, key=lambda i: i.score)
            found[name] = (best.mask, best.score)
    warnings = [f"no mask for {n!r}; it is not a candidate" for n in names if n not in found]
    order = [n for n in names if n in found]
    if not order:
        raise InvalidInputError("observation", f"none of the named objects {names} could be segmented")
    masks = np.stack([found[n][0] for n in order])
    objects = {}
    for n, m in zip(order, masks, strict=True):
        ys, xs = np.nonzero(m)
        objects[n] = ObjectEntry(
            score=found[n][1],
            pixels=int(m.sum()),
            box=[int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1],
            rle=rle_encode(m),
        )
    return SegmentObjectsOut(
        order=order,
        objects=objects,
        masks=ctx.artifacts.put_arrays(masks=masks),
        backend=backend.label,
        fallback=FallbackCounts(fired=st.fired, recovered=st.recovered),
        warnings=warnings,
    ).dump()


def region_specs(selection: SelectionRecord) -> dict[str, tuple[str, str, str]]:
    """Region key → (role, object name, part name)."""
    s = selection
    part = {"tool_grasp": s.grasp_part, "tool_function": s.function_part, "target_function": s.target_part}
    return {k: (REGION_ROLE[k], s.tool if REGION_ROLE[k] == "tool" else s.target, part[k]) for k in REGIONS}


def segment_parts(ctx, state: State, item: str | None) -> dict:
    """The three selected parts in every view of their object: (K, H, W) masks per region."""
    cfg, backend = _backend(ctx)
    specs = region_specs(SelectOut.of(state).selection)
    obs = load_observation(ctx.artifacts, state)
    single = state.options.get("grounding", "multi-view") == "single-view"
    if single:  # the ablation: the observed image is the only view (identity pose), seen where the object is
        eye = np.eye(4)[None]
        seen = {r: obs.mask(specs[k][1])[None] for k, (r, *_) in specs.items()}
        views = {r: {"poses": eye, "rgb": obs.rgb[None]} for r in seen}
        intr = {r: obs.record.intrinsics for r in seen}
    else:
        reg = RegisterOut.items(state)
        views = {role: ctx.artifacts.get_arrays(r.views) for role, r in reg.items()}
        seen = {role: v["triangle"] >= 0 for role, v in views.items()}  # where the grounded mesh is seen
        intr = {role: r.intrinsics for role, r in reg.items()}
    images, prompts, owner, groups = [], [], [], []
    masks: dict[str, np.ndarray] = {}
    for key, (role, name, part) in specs.items():
        groups.append(ViewGroup(name, views[role]["poses"], intr[role]))
        prompt = name if part == name else f"{name} {part}"
        for k, img in enumerate(views[role]["rgb"]):
            images.append(img)
            prompts.append(prompt)
            owner.append((key, k))
        masks[key] = np.zeros(seen[role].shape, bool)
    seg = backend.for_views(obs, groups)
    # All views × parts in one batched call; VLM boxes for the images where text finds nothing.
    st = FallbackStats()
    out = segment_with_fallback(seg, images, prompts, _ask_boxes(ctx, cfg), cfg.score_threshold, st)
    for (key, k), good in zip(owner, out, strict=True):
        if good:
            masks[key][k] = np.logical_or.reduce([i.mask for i in good])
    warnings = []
    for key in list(masks):
        masks[key] &= seen[specs[key][0]]
        if not masks[key].any():
            warnings.append(f"{key}: {specs[key][2]!r} found in no view")
            del masks[key]
    regions = {
        key: PartMasks(
            role=specs[key][0],
            object=specs[key][1],
            part=specs[key][2],
            masks=ctx.artifacts.put_arrays(masks=masks[key]),
            views_with_mask=int(masks[key].any(axis=(1, 2)).sum()),
        )
        for key in REGIONS
        if key in masks
    }
    return SegmentPartsOut(
        regions=regions,
        backend=backend.label,
        fallback=FallbackCounts(fired=st.fired, recovered=st.recovered),
        warnings=warnings,
    ).dump()
