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
    GivenObjects,
    ListPartsOut,
    ObjectEntry,
    PartMasks,
    ReconstructOut,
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
from services.segmenter.geometric import PartSegmentation
from services.segmenter.geometric import segment_parts as segment_geometric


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
    names = EnumerateOut.of(state).names
    obs = load_observation(ctx.artifacts, state)
    if obs.record.objects is not None:
        return _given_objects(ctx, obs.record.objects)
    cfg, backend = _backend(ctx)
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
    objects = {n: _entry(m, found[n][1]) for n, m in zip(order, masks, strict=True)}
    return SegmentObjectsOut(
        order=order,
        objects=objects,
        masks=ctx.artifacts.put_arrays(masks=masks),
        backend=backend.label,
        fallback=FallbackCounts(fired=st.fired, recovered=st.recovered),
        warnings=warnings,
    ).dump()


def _entry(mask: np.ndarray, score: float) -> ObjectEntry:
    """One object's summary: score, pixel count, box (x0, y0, x1, y1 exclusive) and RLE of its (H, W) mask."""
    ys, xs = np.nonzero(mask)
    return ObjectEntry(
        score=score,
        pixels=int(mask.sum()),
        box=[int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1],
        rle=rle_encode(mask),
    )


def _given_objects(ctx, given: GivenObjects) -> dict:
    """The client's masks (``observation.objects``, checked by the gateway) as this stage's output."""
    masks = ctx.artifacts.get_arrays(given.masks)["masks"].astype(bool)
    objects = {n: _entry(m, 1.0) for n, m in zip(given.names, masks, strict=True)}
    return SegmentObjectsOut(
        order=list(given.names),
        objects=objects,
        masks=given.masks,
        backend="client",
        fallback=FallbackCounts(),
    ).dump()


def _geometric_parts(ctx, state: State, specs: dict, obs, observed_view: bool = False) -> dict:
    """The CPU part segmenter (:mod:`services.segmenter.geometric`): each region's object mesh split into
    its listed parts by shape, the part's faces seen in each view (the views' triangle ids). With
    ``observed_view`` (single-view grounding) the one view is the observing camera: the registered mesh
    rendered with the observation's intrinsics, kept where the observed object mask is."""
    reg = RegisterOut.items(state)
    recon = ReconstructOut.items(state)
    listed = {n: o.parts for n, o in ListPartsOut.items(state).items()}
    by_object: dict[str, PartSegmentation] = {}
    masks, warnings, notes = {}, [], {}
    for key, (role, name, part) in specs.items():
        r = reg[role]
        mesh = ctx.artifacts.get_arrays(r.mesh)
        if name not in by_object:
            by_object[name] = segment_geometric(
                mesh["vertices"], mesh["faces"], listed.get(name, []), up=_up(recon[role], obs)
            )
            notes[name] = f"{by_object[name].layout}: " + "; ".join(by_object[name].notes)
        seg = by_object[name]
        faces = seg.face_mask(part)
        if part not in seg.parts and len(seg.parts) > 1:
            warnings.append(
                f"{key}: {part!r} is not among {name}'s parts {seg.parts}; the whole object is used"
            )
        if observed_view:
            from services.common.render import RaycastRenderer, RenderMesh

            renderer = RaycastRenderer([RenderMesh(mesh["vertices"], mesh["faces"], 1)])
            tri = renderer.render(obs.intrinsics, [np.eye(4)]).triangle
            masks[key] = (tri >= 0) & faces[np.clip(tri, 0, None)] & obs.mask(name)[None]
        else:
            tri = ctx.artifacts.get_arrays(r.views)["triangle"]
            masks[key] = (tri >= 0) & faces[np.clip(tri, 0, None)]
    return {"masks": masks, "warnings": warnings, "notes": notes}


def _up(rec: ReconstructOut, obs) -> np.ndarray | None:
    """The up direction in the camera frame: the support plane's normal, else the camera pose's world z."""
    plane = rec.metadata.get("support_plane")
    if plane is not None:
        return np.asarray(plane[:3], float)
    if obs.T_world_camera is not None:
        return obs.T_world_camera[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    return None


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
    geometric = cfg.parts == "geometric" or (
        cfg.parts == "auto" and obs.truth is None and not backend.serves_images
    )
    if geometric:
        found = _geometric_parts(ctx, state, specs, obs, observed_view=single)
        label = "geometric (mesh shape, observed view)" if single else "geometric (mesh shape)"
        return _parts_out(ctx, specs, found, label)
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
    for key in list(masks):
        masks[key] &= seen[specs[key][0]]
    return _parts_out(
        ctx,
        specs,
        {"masks": masks, "warnings": [], "notes": {}},
        backend.label,
        FallbackCounts(fired=st.fired, recovered=st.recovered),
    )


def _parts_out(ctx, specs: dict, found: dict, label: str, fallback: FallbackCounts | None = None) -> dict:
    """Region masks (key → (K, H, W) bool) → the stage's output; a region seen in no view is dropped."""
    masks, warnings = found["masks"], list(found["warnings"])
    for key in list(masks):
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
        backend=label,
        fallback=fallback or FallbackCounts(),
        warnings=warnings,
        notes=found["notes"],
    ).dump()
