"""The segmenter Protocols (a batched ``Segmenter``; the ``SegmenterBackend`` settings build) and the result type."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from services.common.errors import InvalidInputError
from services.common.observation import Observation

Box = tuple[float, float, float, float]  # x0, y0, x1, y1 in pixels (x1, y1 exclusive)


@dataclass
class Instance:
    """One segment: ``mask`` (H, W) bool at the input resolution, its ``box``, a ``score`` in [0, 1]."""

    mask: np.ndarray
    box: Box
    score: float
    label: str = ""

    @classmethod
    def from_mask(cls, mask: np.ndarray, score: float, label: str = "") -> Instance:
        ys, xs = np.nonzero(mask)
        if len(xs) == 0:
            raise InvalidInputError("mask", "an instance needs at least one pixel")
        return cls(
            mask.astype(bool),
            (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)),
            float(score),
            label,
        )


class Segmenter(Protocol):
    """``segment(images, text, boxes)`` → per image a list of instances. ``images`` (N of (H, W, 3) uint8) go
    in one batched call (the 8 rendered views together); ``text`` is one prompt for all images or one per
    image; ``boxes`` optional per-image box prompts. ``name`` says which backend produced the masks."""

    name: str

    def segment(
        self,
        images: list[np.ndarray],
        text: str | list[str | None] | None = None,
        boxes: list[list[Box]] | None = None,
    ) -> list[list[Instance]]: ...


@dataclass
class ViewGroup:
    """K rendered views of one object (the grounder's ``register`` output): ``poses`` (K, 4, 4)
    T_camera_view, ``intrinsics`` of the views (an ``Intrinsics`` dict)."""

    object: str
    poses: Any
    intrinsics: dict


class SegmenterBackend(Protocol):
    """What the settings build (``SEGMENTER_BACKEND``): binds a :class:`Segmenter` to what it segments.
    A model (SAM3) returns itself; the oracle builds one from the scene's truth. ``serves_images``: whether
    it segments uploaded images (not only scene-kit scenes). Stages call these and never ask which
    backend they have."""

    name: str
    label: str
    serves_images: bool

    def for_observation(self, obs: Observation) -> Segmenter:
        """The segmenter for (copies of) the observation's RGB image."""
        ...

    def for_views(self, obs: Observation, groups: list[ViewGroup]) -> Segmenter:
        """The segmenter for rendered views: the groups' images, concatenated in order."""
        ...


def per_image(value: str | list[str | None] | None, n: int, field: str) -> list[str | None]:
    """Broadcast one text prompt to ``n`` images, or check a per-image list."""
    if value is None or isinstance(value, str):
        return [value] * n
    if len(value) != n:
        raise InvalidInputError(field, f"expected {n} entries (one per image), got {len(value)}")
    return list(value)
