"""AGD20K and PIAD metrics against independent, naive implementations written here (loops, pairwise AUC),
hand-computed cases, properties and edge cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.evaluation.metrics import (
    MetricInputError,
    agd20k_scores,
    kld,
    nss,
    piad_sample,
    piad_scores,
    prepare_agd20k,
    sim,
)

EPS = 1e-12


def _naive_kld(p, g):
    sp, sg = sum(p.ravel()) + EPS, sum(g.ravel()) + EPS
    return sum(
        (b / sg) * math.log((b / sg) / (a / sp + EPS) + EPS)
        for a, b in zip(p.ravel(), g.ravel(), strict=True)
    )


def _naive_sim(p, g):
    sp, sg = sum(p.ravel()) + EPS, sum(g.ravel()) + EPS
    return sum(min(a / sp, b / sg) for a, b in zip(p.ravel(), g.ravel(), strict=True))


def _naive_nss(p, g):
    p, g = p.ravel() / 255.0, g.ravel() / 255.0
    mu = sum(p) / len(p)
    sd = math.sqrt(sum((x - mu) ** 2 for x in p) / len(p))
    lo, hi = min(g), max(g)
    fix = [1.0 if (x - lo) / (hi - lo + 1e-12) > 0.1 else 0.0 for x in g]
    return sum((x - mu) / sd * f for x, f in zip(p, fix, strict=True)) / sum(f + 1e-12 for f in fix)


def _naive_auc(scores, labels):
    pos = [s for s, t in zip(scores, labels, strict=True) if t]
    neg = [s for s, t in zip(scores, labels, strict=True) if not t]
    wins = sum(1.0 if a > b else 0.5 if a == b else 0.0 for a in pos for b in neg)
    return wins / (len(pos) * len(neg))


def _naive_aiou(scores, labels):
    out = []
    for k in range(20):
        thr = k / 19
        inter = sum(1 for s, t in zip(scores, labels, strict=True) if s >= thr and t)
        union = sum(1 for s, t in zip(scores, labels, strict=True) if s >= thr or t)
        out.append(inter / union)
    return sum(out) / 20


def test_agd20k_metrics_match_naive_loops():
    rng = np.random.default_rng(0)
    for _ in range(5):
        p = rng.random((12, 9))
        g = rng.random((12, 9)) * (rng.random((12, 9)) > 0.6)
        assert kld(p, g) == pytest.approx(_naive_kld(p, g), rel=1e-9)
        assert sim(p, g) == pytest.approx(_naive_sim(p, g), rel=1e-9)
        assert nss(p, g) == pytest.approx(_naive_nss(p, g), rel=1e-9)


def test_agd20k_hand_computed_case():
    # Two pixels: prediction (1, 0), ground truth (1, 1). SIM = min(1, .5) + min(0, .5) = 0.5.
    p, g = np.array([[1.0, 0.0]]), np.array([[1.0, 1.0]])
    assert sim(p, g) == pytest.approx(0.5)
    # KLD = 2 · 0.5 · log(0.5 / (x + ε) + ε) with x = 1 and 0.
    assert kld(p, g) == pytest.approx(0.5 * math.log(0.5 + EPS) + 0.5 * math.log(0.5 / EPS + EPS), rel=1e-9)
    # NSS: pred standardised (1, -1); gt constant → min-max 0 → no fixation → 0.
    assert nss(p, g) == pytest.approx(0.0)
    # Ground truth (1, 0): one fixation on the pixel whose standardised value is +1.
    assert nss(p, np.array([[1.0, 0.0]])) == pytest.approx(1.0, rel=1e-9)


def test_agd20k_properties_and_protocol():
    rng = np.random.default_rng(1)
    gt = (rng.random((60, 80)) * 255).astype(np.uint8)
    gt[0, 0], gt[0, 1] = 0, 255  # so that min-max normalising the prediction leaves it equal to gt / 255
    same = agd20k_scores(gt.astype(float), gt)
    assert same["SIM"] == pytest.approx(1.0, abs=1e-6) and abs(same["KLD"]) < 1e-6
    for _ in range(5):
        s = agd20k_scores(rng.random((30, 50)), gt)
        assert 0.0 <= s["SIM"] <= 1.0 and s["KLD"] >= -1e-9
    # Resized to 224 × 224 (OpenCV bilinear), gt / 255, prediction min-max normalised; or gt's own size.
    p, m = prepare_agd20k(rng.random((30, 50)) * 7 + 3, gt)
    assert p.shape == m.shape == (224, 224) and p.min() == 0.0 and p.max() == 1.0 and m.max() <= 1.0
    p, m = prepare_agd20k(rng.random((30, 50)), gt, native=True)
    assert p.shape == m.shape == (60, 80)
    # A prediction's scale and bit depth do not matter.
    raw = rng.random((60, 80))
    a = agd20k_scores(raw, gt)
    b = agd20k_scores(np.round(raw * 65535).astype(np.uint16), gt)
    assert a["SIM"] == pytest.approx(b["SIM"], abs=1e-4)


def test_agd20k_edge_cases():
    gt = np.zeros((20, 20), np.uint8)
    gt[5:10, 5:10] = 255
    s = agd20k_scores(np.zeros((20, 20)), gt)  # an all-zero (constant) prediction: no NaN
    assert s["SIM"] == 0.0 and s["NSS"] == 0.0 and s["KLD"] > 15  # ≈ log(1 / (pixels on the part · ε))
    s = agd20k_scores(np.random.default_rng(2).random((20, 20)), np.zeros((20, 20), np.uint8))
    assert s == {"KLD": 0.0, "SIM": 0.0, "NSS": 0.0}  # an all-zero ground truth
    bad = np.ones((20, 20))
    bad[3, 3] = np.nan
    with pytest.raises(MetricInputError, match="prediction: contains NaN"):
        agd20k_scores(bad, gt)


def test_piad_metrics_match_naive_implementations():
    rng = np.random.default_rng(3)
    for _ in range(5):
        p = np.round(rng.random(200), 2)  # ties on purpose
        g = np.clip(rng.random(200) * 1.3 - 0.2, 0, 1)
        s = piad_sample(p, g)
        labels = [x >= 0.5 for x in g]
        assert s["AUC"] == pytest.approx(_naive_auc(list(p), labels), rel=1e-12)
        assert s["aIoU"] == pytest.approx(_naive_aiou(list(p), labels), rel=1e-12)
        assert s["SIM"] == pytest.approx(_naive_sim(p, g), rel=1e-9)
        assert s["MAE"] == pytest.approx(sum(abs(a - b) for a, b in zip(p, g, strict=True)) / 200, rel=1e-12)


def test_piad_properties_aggregation_and_edge_cases():
    g = np.zeros(100)
    g[:30] = 1.0
    perfect = piad_sample(g * 0.9 + 0.05, g)
    assert perfect["AUC"] == 1.0 and perfect["SIM"] == pytest.approx(30 * 0.95 / 32)
    # No positive point: NaN AUC and aIoU, ignored by the overall NaN-mean; SIM and MAE plain means.
    preds = np.stack([g * 0.9 + 0.05, np.full(100, 0.2)])
    gts = np.stack([g, np.zeros(100)])
    res = piad_scores(preds, gts, ["grasp", "cut"])
    first, second = res.samples
    assert math.isnan(second["AUC"]) and math.isnan(second["aIoU"])
    o = res.overall()
    assert o["AUC"] == pytest.approx(100.0) and o["aIoU"] == pytest.approx(first["aIoU"] * 100)
    assert o["MAE"] == pytest.approx((first["MAE"] + second["MAE"]) / 2)
    assert o["SIM"] == pytest.approx((first["SIM"] + second["SIM"]) / 2)
    per = res.per_affordance()
    assert per["grasp"]["n"] == 1 and math.isnan(per["cut"]["AUC"])
    with pytest.raises(MetricInputError, match="NaN"):
        piad_scores(np.full((1, 100), np.nan), gts[:1])
    with pytest.raises(MetricInputError, match=r"in \[0, 1\]"):
        piad_scores(preds * 2, gts)
    with pytest.raises(MetricInputError, match="shape"):
        piad_scores(preds[:, :50], gts)
    with pytest.raises(MetricInputError, match="every point is positive"):
        piad_sample(np.full(10, 0.5), np.ones(10))
