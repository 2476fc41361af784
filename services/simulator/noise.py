"""Segmenter-like noise for synthetic benchmarks and tests: part masks from the scene kit's labels made
as imperfect as a real segmenter's (morphology, false-positive blobs, missed views)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def corrupt_masks(
    masks: np.ndarray,
    rng: np.random.Generator,
    max_morph_px: int = 3,
    blobs_per_view: int = 2,
    blob_radius_px: tuple[int, int] = (6, 18),
    drop_views: int = 1,
    support: np.ndarray | None = None,
) -> np.ndarray:
    """Segmenter-like noise: per view random erosion/dilation, false-positive blobs (inside ``support``,
    e.g. the object's silhouette), and ``drop_views`` views with an empty mask."""
    out = np.array(masks, dtype=bool)
    K, H, W = out.shape
    yy, xx = np.mgrid[:H, :W]
    for k in range(K):
        px = int(rng.integers(-max_morph_px, max_morph_px + 1))
        if px > 0:
            out[k] = ndimage.binary_dilation(out[k], iterations=px)
        elif px < 0:
            out[k] = ndimage.binary_erosion(out[k], iterations=-px)
        allowed = support[k] if support is not None else np.ones((H, W), bool)
        cand = np.argwhere(allowed)
        for _ in range(blobs_per_view if len(cand) else 0):
            cy, cx = cand[rng.integers(len(cand))]
            r = rng.integers(*blob_radius_px)
            out[k] |= ((yy - cy) ** 2 + (xx - cx) ** 2 <= r * r) & allowed
    for k in rng.choice(K, size=min(drop_views, K), replace=False):
        out[k] = False
    return out
