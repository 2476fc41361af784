"""AGD20K and PIAD metrics, exactly as the reference evaluation code computes them.

AGD20K (Cross-View-AG ``code/cvpr/test.py`` + ``utils/evaluation.py``, which LOCATE reuses): the ground
truth (8-bit grey) is divided by 255; prediction and ground truth are resized to 224 × 224 with OpenCV's
bilinear ``cv2.resize``; the prediction is min-max normalised. With ε = 1e-12 and each map divided by its sum
(+ ε): ``KLD = Σ M′ log(M′ / (M + ε) + ε)``, ``SIM = Σ min(M, M′)``. NSS: the prediction standardised by its
mean and std, the ground truth min-max normalised (+1e-12) and binarised at > 0.1,
``NSS = Σ(ŝ · fix) / Σ(fix + 1e-12)``. Scores are plain means over images. ``native=True`` keeps the ground
truth's own size (the prediction is resized to it), the variant the reference leaves commented out.

Two guards the reference lacks, both for maps it would turn into NaN: a constant prediction min-max
normalises to all zeros (the reference divides 0 by 0), and its standardised map is all zeros (std = 0), so
its NSS is 0. NaN or infinite input is refused (:class:`MetricInputError`).

PIAD (IAGNet ``evalization.py`` + ``utils/eval.py``), per sample of N points (2048 in PIAD): SIM (ε = 1e-12,
both normalised to sum 1), ``MAE = Σ|pred − gt| / N``, ground truth binarised at ≥ 0.5, AUC = ROC AUC of the
scores (scikit-learn), ``aIoU`` = mean over the 20 thresholds ``linspace(0, 1, 20)`` of IoU(pred ≥ t, gt). A
sample with no positive point has NaN AUC and aIoU. Overall AUC and aIoU are NaN-means over samples, SIM and
MAE plain means; per-affordance means likewise. AUC and aIoU are reported × 100, as the paper does.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from services.common.errors import InvalidInputError

EPS = 1e-12
AGD_SIZE = 224
IOU_THRESHOLDS = np.linspace(0, 1, 20)


class MetricInputError(InvalidInputError):
    """A map or score array that cannot be scored (NaN, wrong shape, out of range)."""


def _finite(a: np.ndarray, field: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if not np.isfinite(a).all():
        raise MetricInputError(field, "contains NaN or infinite values")
    return a


# ------------------------------------------------------------------------------------------------ AGD20K
def kld(pred: np.ndarray, gt: np.ndarray, eps: float = EPS) -> float:
    """KL divergence of the ground truth from the prediction (both normalised to sum 1). Lower is better."""
    m1, m2 = pred / (pred.sum() + eps), gt / (gt.sum() + eps)
    return float(np.sum(m2 * np.log(m2 / (m1 + eps) + eps)))


def sim(pred: np.ndarray, gt: np.ndarray, eps: float = EPS) -> float:
    """Histogram intersection of the two maps normalised to sum 1, in [0, 1]. Higher is better."""
    m1, m2 = pred / (pred.sum() + eps), gt / (gt.sum() + eps)
    return float(np.sum(np.minimum(m1, m2)))


def nss(pred: np.ndarray, gt: np.ndarray) -> float:
    """Normalised scanpath saliency: the mean standardised prediction on the ground truth's fixations
    (gt min-max normalised, > 0.1). Higher is better. Both maps are divided by 255 first, as the reference
    does (NSS does not depend on that scale)."""
    pred, gt = pred / 255.0, gt / 255.0
    std = np.std(pred)
    smap = (pred - np.mean(pred)) / std if std > 0 else np.zeros_like(pred)
    fix = (gt - np.min(gt)) / (np.max(gt) - np.min(gt) + 1e-12)
    fix = (fix > 0.1).astype(np.float64)
    return float(np.sum(smap * fix) / np.sum(fix + 1e-12))


def resize_bilinear(a: np.ndarray, width: int, height: int) -> np.ndarray:
    """OpenCV's bilinear resize (``cv2.resize`` default), as the reference uses."""
    import cv2

    return cv2.resize(np.asarray(a, dtype=np.float64), (int(width), int(height)))


def minmax(a: np.ndarray) -> np.ndarray:
    """(a − min) / (max − min); a constant map becomes all zeros (the reference would give NaN)."""
    lo, hi = float(a.min()), float(a.max())
    return (a - lo) / (hi - lo) if hi > lo else np.zeros_like(a)


def prepare_agd20k(pred: np.ndarray, gt: np.ndarray, native: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(prediction of any size and scale, 8-bit ground truth) → the two maps the metrics compare: both at
    224 × 224 (or the ground truth's size with ``native``), gt / 255, prediction min-max normalised."""
    p = _finite(pred, "prediction")
    g = _finite(gt, "ground truth")
    if p.ndim != 2 or g.ndim != 2:
        raise MetricInputError("map", f"expected 2-D maps, got {p.shape} and {g.shape}")
    mask = g / 255.0
    if native:
        p = resize_bilinear(p, mask.shape[1], mask.shape[0]) if p.shape != mask.shape else p
    else:
        p = resize_bilinear(p, AGD_SIZE, AGD_SIZE)
        mask = resize_bilinear(mask, AGD_SIZE, AGD_SIZE)
    return minmax(p), mask


def agd20k_scores(pred: np.ndarray, gt: np.ndarray, native: bool = False) -> dict[str, float]:
    """KLD, SIM and NSS of one image (see the module docstring for the protocol)."""
    p, m = prepare_agd20k(pred, gt, native)
    return {"KLD": kld(p, m), "SIM": sim(p, m), "NSS": nss(p, m)}


@dataclass
class AGD20KResult:
    """Per image scores (key → KLD/SIM/NSS) and their means, overall and per affordance."""

    per_image: dict[str, dict[str, float]] = field(default_factory=dict)
    affordance: dict[str, str] = field(default_factory=dict)

    def add(self, key: str, affordance: str, scores: dict[str, float]) -> None:
        self.per_image[key] = scores
        self.affordance[key] = affordance

    def overall(self) -> dict[str, float]:
        if not self.per_image:
            raise MetricInputError("predictions", "no image was scored")
        return {m: float(np.mean([s[m] for s in self.per_image.values()])) for m in ("KLD", "SIM", "NSS")}

    def per_affordance(self) -> dict[str, dict[str, float]]:
        groups: dict[str, list[dict[str, float]]] = defaultdict(list)
        for k, s in self.per_image.items():
            groups[self.affordance[k]].append(s)
        return {
            a: {m: float(np.mean([s[m] for s in g])) for m in ("KLD", "SIM", "NSS")} | {"n": len(g)}
            for a, g in sorted(groups.items())
        }


# ------------------------------------------------------------------------------------------------ PIAD
def piad_sample(pred: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """SIM, MAE, AUC and aIoU (AUC and aIoU as fractions; NaN when ``gt`` has no point ≥ 0.5) of one
    sample: ``pred`` and ``gt`` (N,) per-point scores in [0, 1]."""
    from sklearn.metrics import roc_auc_score

    p = _finite(pred, "prediction").ravel()
    g = _finite(gt, "ground truth").ravel()
    if p.shape != g.shape:
        raise MetricInputError("prediction", f"has {p.size} points, the ground truth {g.size}")
    if p.size == 0:
        raise MetricInputError("prediction", "has no points")
    out = {"SIM": sim(p, g), "MAE": float(np.sum(np.abs(p - g)) / p.size)}
    t = (g >= 0.5).astype(int)
    if t.sum() == 0:
        return out | {"AUC": float("nan"), "aIoU": float("nan")}
    # roc_auc_score needs both classes; with every point positive the reference raises too, so say so.
    if t.sum() == t.size:
        raise MetricInputError("ground truth", "every point is positive: ROC AUC is undefined")
    ious = []
    for thr in IOU_THRESHOLDS:
        m = (p >= thr).astype(int)
        ious.append(np.sum(m & t) / np.sum(m | t))
    return out | {"AUC": float(roc_auc_score(t, p)), "aIoU": float(np.mean(ious))}


@dataclass
class PIADResult:
    """Per-sample scores and their aggregation (AUC and aIoU × 100 in ``overall`` / ``per_affordance``)."""

    samples: list[dict[str, float]]
    affordances: list[str | None]

    def overall(self) -> dict[str, float]:
        if not self.samples:
            raise MetricInputError("predictions", "no sample was scored")
        return _aggregate(self.samples)

    def per_affordance(self) -> dict[str, dict[str, float]]:
        groups: dict[str, list[dict[str, float]]] = defaultdict(list)
        for s, a in zip(self.samples, self.affordances, strict=True):
            if a is not None:
                groups[a].append(s)
        return {a: _aggregate(g) | {"n": len(g)} for a, g in sorted(groups.items())}


def _aggregate(samples: list[dict[str, float]]) -> dict[str, float]:
    col = {m: np.array([s[m] for s in samples], dtype=np.float64) for m in ("aIoU", "AUC", "SIM", "MAE")}
    with np.errstate(all="ignore"):
        nanmean = {
            m: float(np.nanmean(col[m])) if np.isfinite(col[m]).any() else float("nan")
            for m in ("aIoU", "AUC")
        }
    return {
        "aIoU": nanmean["aIoU"] * 100,
        "AUC": nanmean["AUC"] * 100,
        "SIM": float(np.mean(col["SIM"])),
        "MAE": float(np.mean(col["MAE"])),
    }


def piad_scores(
    preds: np.ndarray, gts: np.ndarray, affordances: Sequence[str | None] | None = None
) -> PIADResult:
    """``preds`` and ``gts`` (S, N) per-point scores in [0, 1] → per-sample metrics and their means."""
    p = _finite(preds, "prediction")
    g = _finite(gts, "ground truth")
    if p.ndim != 2 or p.shape != g.shape:
        raise MetricInputError("prediction", f"shape {p.shape} does not match the ground truth {g.shape}")
    for name, a in (("prediction", p), ("ground truth", g)):
        if a.min() < 0 or a.max() > 1:
            raise MetricInputError(name, f"values must be in [0, 1], got [{a.min():.3g}, {a.max():.3g}]")
    affs = list(affordances) if affordances is not None else [None] * len(p)
    if len(affs) != len(p):
        raise MetricInputError("affordances", f"{len(affs)} names for {len(p)} samples")
    return PIADResult([piad_sample(pi, gi) for pi, gi in zip(p, g, strict=True)], affs)
