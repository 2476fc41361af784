"""The AGD20K and PIAD readers on small fixtures in the published layouts, the `grow2 eval` commands, and
every layout error naming its file with nothing written."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from services.cli import app
from services.evaluation.datasets import (
    AFFORDANCES,
    DatasetError,
    evaluate_agd20k,
    evaluate_piad,
    evaluate_piad_arrays,
)
from services.evaluation.metrics import agd20k_scores, piad_scores

RUN = CliRunner()


@pytest.fixture
def agd(tmp_path):
    """AGD20K/Unseen/testset/GT/{aff}/{obj}/NAME.png and a prediction folder mirroring it (other sizes,
    8- and 16-bit)."""
    rng = np.random.default_rng(0)
    data, pred = tmp_path / "AGD20K", tmp_path / "pred"
    items = [("cut", "knife", "k_001.png"), ("cut", "scissors", "s_002.png"), ("hold", "cup", "c_003.png")]
    truth = {}
    for k, (aff, obj, name) in enumerate(items):
        gt = np.zeros((48, 64), np.uint8)
        gt[10 + k : 30, 12 : 40 + k] = (rng.random((20 - k, 28 + k)) * 255).astype(np.uint8)
        (data / "Unseen" / "testset" / "GT" / aff / obj).mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(data / "Unseen" / "testset" / "GT" / aff / obj / name), gt)
        p = rng.random((30, 40))
        (pred / aff / obj).mkdir(parents=True, exist_ok=True)
        img = np.round(p * (65535 if k == 1 else 255)).astype(np.uint16 if k == 1 else np.uint8)
        cv2.imwrite(str(pred / aff / obj / name), img)
        truth[f"{aff}/{obj}/{name}"] = (img.astype(float), gt.astype(float), aff)
    return data, pred, truth


def test_agd20k_reads_the_layout_and_matches_the_metrics(agd):
    data, pred, truth = agd
    res = evaluate_agd20k(data, pred, "Unseen")
    assert set(res.per_image) == set(truth)
    for key, (p, g, _) in truth.items():
        assert res.per_image[key] == pytest.approx(agd20k_scores(p, g))
    overall = res.overall()
    assert overall["SIM"] == pytest.approx(np.mean([s["SIM"] for s in res.per_image.values()]))
    assert res.per_affordance()["cut"]["n"] == 2
    native = evaluate_agd20k(data, pred, "Unseen", native=True)
    assert native.per_image != res.per_image


def test_agd20k_layout_errors_name_the_file(agd, tmp_path):
    data, pred, _ = agd
    (pred / "hold" / "cup" / "c_003.png").unlink()
    with pytest.raises(DatasetError, match=r"c_003\.png: no such file \(prediction"):
        evaluate_agd20k(data, pred)
    with pytest.raises(DatasetError, match=r"Seen/testset/GT: no such folder"):
        evaluate_agd20k(data, pred, "Seen")
    (pred / "hold" / "cup" / "c_003.png").write_bytes(b"not a png")
    with pytest.raises(DatasetError, match="not a readable image"):
        evaluate_agd20k(data, pred)
    out = tmp_path / "scores.json"
    r = RUN.invoke(app, ["eval", "agd20k", "--data", str(data), "--pred", str(pred), "--json", str(out)])
    assert r.exit_code == 2 and "c_003.png" in r.output and not out.exists()


def test_grow2_eval_agd20k_prints_the_table_and_writes_json(agd, tmp_path):
    data, pred, _ = agd
    out = tmp_path / "scores.json"
    r = RUN.invoke(app, ["eval", "agd20k", "--data", str(data), "--pred", str(pred), "--json", str(out)])
    assert r.exit_code == 0, r.output
    assert "| KLD (↓) | SIM (↑) | NSS (↑) |" in r.output and "| cut |" in r.output
    d = json.loads(out.read_text())
    assert set(d) == {"KLD", "SIM", "NSS", "per_affordance"} and d["per_affordance"]["hold"]["n"] == 1


def _piad(tmp_path, n_samples=3, n_points=64):
    """Data/Unseen/{Img_Test.txt, Point_Test.txt} listing files relative to the checkout, as released."""
    rng = np.random.default_rng(1)
    root = tmp_path / "IAGNet"
    setting = root / "Data" / "Unseen"
    setting.mkdir(parents=True)
    imgs, pts, gts, affs = [], [], [], []
    for i in range(n_samples):
        obj, aff = ("Mug", "grasp") if i % 2 == 0 else ("Knife", "cut")
        img = f"Data/Unseen/Img/Test/{obj}/{aff}/Img_Test_{obj}_{aff}_{i}.jpg"
        pt = f"Data/Unseen/Point/Test/{obj}/Point_Test_{obj}_{i}.txt"
        labels = (rng.random((n_points, len(AFFORDANCES))) > 0.7) * rng.random((n_points, len(AFFORDANCES)))
        xyz = rng.normal(size=(n_points, 3))
        (root / pt).parent.mkdir(parents=True, exist_ok=True)
        (root / pt).write_text(
            "\n".join(
                f"id{i} {obj} " + " ".join(f"{v:.6f}" for v in (*xyz[j], *labels[j])) for j in range(n_points)
            )
            + "\n"
        )
        imgs.append(img)
        pts.append(pt)
        gts.append(np.round(labels[:, AFFORDANCES.index(aff)], 6))
        affs.append(aff)
    (setting / "Img_Test.txt").write_text("\n".join(imgs) + "\n")
    (setting / "Point_Test.txt").write_text("\n".join(pts) + "\n")
    pred = np.clip(np.stack(gts) + rng.normal(0, 0.2, (n_samples, n_points)), 0, 1)
    np.save(tmp_path / "pred.npy", pred)
    return setting, tmp_path / "pred.npy", np.stack(gts), affs


def test_piad_reads_the_layout_and_matches_the_metrics(tmp_path):
    setting, pred, gts, affs = _piad(tmp_path)
    res = evaluate_piad(setting, pred)
    ref = piad_scores(np.load(pred), gts, affs)
    assert res.overall() == pytest.approx(ref.overall(), nan_ok=True)
    assert set(res.per_affordance()) == {"grasp", "cut"}


def test_piad_layout_errors_name_the_file(tmp_path):
    setting, pred, _, _ = _piad(tmp_path)
    np.save(tmp_path / "short.npy", np.load(pred)[:, :10])
    with pytest.raises(DatasetError, match=r"short\.npy: shape \(3, 10\); the test set is \(3, 64\)"):
        evaluate_piad(setting, tmp_path / "short.npy")
    lines = (setting / "Img_Test.txt").read_text().splitlines()
    (setting / "Img_Test.txt").write_text("\n".join([*lines, "Img_Test_Mug_fly_9.jpg"]) + "\n")
    with pytest.raises(DatasetError, match=r"Point_Test\.txt: 3 point files for 4 images"):
        evaluate_piad(setting, pred)
    (setting / "Img_Test.txt").write_text("\n".join(lines) + "\n")
    missing = (setting / "Point_Test.txt").read_text().splitlines()[1]
    (setting.parent.parent / missing).unlink()
    with pytest.raises(DatasetError, match=r"Point_Test\.txt: line 2: .* not found"):
        evaluate_piad(setting, pred)
    with pytest.raises(DatasetError, match=r"Img_Test\.txt: no such file"):
        evaluate_piad(tmp_path, pred)


def test_grow2_eval_piad_on_plain_arrays(tmp_path):
    rng = np.random.default_rng(2)
    gt = (rng.random((4, 2048)) > 0.8).astype(float)
    pred = np.clip(gt * 0.7 + rng.random((4, 2048)) * 0.3, 0, 1)
    np.save(tmp_path / "P.npy", pred)
    np.save(tmp_path / "G.npy", gt)
    (tmp_path / "A.json").write_text(json.dumps(["grasp", "grasp", "cut", "pour"]))
    out = tmp_path / "piad.json"
    args = ["eval", "piad", "--pred", str(tmp_path / "P.npy"), "--gt", str(tmp_path / "G.npy")]
    r = RUN.invoke(app, [*args, "--affordances", str(tmp_path / "A.json"), "--json", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    ref = evaluate_piad_arrays(tmp_path / "P.npy", tmp_path / "G.npy").overall()
    assert {k: d[k] for k in ("aIoU", "AUC", "SIM", "MAE")} == pytest.approx(ref)
    assert d["per_affordance"]["grasp"]["n"] == 2 and 0 <= d["AUC"] <= 100
    np.save(tmp_path / "bad.npy", np.full((4, 2048), np.nan))
    r = RUN.invoke(
        app, ["eval", "piad", "--pred", str(tmp_path / "bad.npy"), "--gt", str(tmp_path / "G.npy")]
    )
    assert r.exit_code == 2 and "bad.npy" in r.output and "NaN" in r.output
    r = RUN.invoke(app, ["eval", "piad", "--pred", str(tmp_path / "P.npy")])
    assert r.exit_code == 2 and "give --data" in r.output
