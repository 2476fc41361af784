"""The paper's VLM box fallback: when a text prompt yields nothing above threshold in an image, ask the
VLM for boxes of that part and prompt the segmenter with them. Counts how often it fires."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from services.segmenter.backends.base import Box, Instance, Segmenter, per_image


@dataclass
class FallbackStats:
    images: int = 0
    fired: int = 0
    recovered: int = 0
    per_image: list[bool] = field(default_factory=list)


def segment_with_fallback(
    segmenter: Segmenter,
    images: list[np.ndarray],
    text: str | list[str],
    ask_boxes: Callable[[np.ndarray, str], list[Box]] | None,
    threshold: float = 0.5,
    stats: FallbackStats | None = None,
) -> list[list[Instance]]:
    """Text-prompted segmentation of all ``images`` in one call (``text``: one prompt, or one per image);
    images with no instance scoring ≥ threshold get VLM boxes (``ask_boxes(image, prompt)``) and a second,
    box-prompted batched call. ``ask_boxes=None``: no fallback. Returns per image the instances ≥ threshold."""
    stats = stats if stats is not None else FallbackStats()
    texts = per_image(text, len(images), "text")
    first = [[i for i in inst if i.score >= threshold] for inst in segmenter.segment(images, text)]
    missing = [k for k, inst in enumerate(first) if not inst]
    stats.images += len(images)
    stats.per_image = [k in missing for k in range(len(images))]
    if not missing or ask_boxes is None:
        return first
    stats.fired += len(missing)
    boxes = [ask_boxes(images[k], texts[k]) for k in missing]
    asked = [k for k, b in zip(missing, boxes, strict=True) if b]
    if asked:
        prompt = text if isinstance(text, str) else [texts[k] for k in asked]
        second = segmenter.segment([images[k] for k in asked], prompt, [b for b in boxes if b])
        for k, inst in zip(asked, second, strict=True):
            good = [i for i in inst if i.score >= threshold]
            if good:
                first[k] = good
                stats.recovered += 1
    return first
