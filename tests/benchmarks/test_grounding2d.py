"""The scene-kit GROW2Bench-style benchmark end to end (embedded jobs), its ground truth, resumption and
bad arguments."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from services.benchmarks.grounding2d import BenchSettings, _scene, ground_truth, score_scene
from services.cli import app

pytestmark = pytest.mark.slow


def test_scenes_have_one_acceptable_tool_and_its_part_is_the_ground_truth():
    s = _scene("cut", 0, 0.0)
    roles = [o.role for o in s.objects]
    assert roles.count("target") == 1 and roles.count("candidate") == 5 and len(s.acceptable_tools()) == 1
    gt = ground_truth(s)
    assert gt["mask"].any() and gt["mask"].shape == (s.intrinsics.height, s.intrinsics.width)
    assert gt["points"].shape == (2048, 3) and 0 < gt["labels"].sum() < 2048


def test_a_failed_job_scores_zero():
    s = _scene("pound", 0, 0.0)
    rec = score_scene(None, s, {"status": "failed", "error": "segment_objects: boom"})
    assert rec["selection"] == 0.0 and rec["IoU"] == 0.0 and "boom" in rec["error"]


def test_grow2_bench_grounding_2d_runs_writes_and_resumes(tmp_path):
    out = tmp_path / "bench"
    args = ["bench", "grounding-2d", "--out", str(out), "--tasks", "cut,sweep", "--scenes", "1"]
    r = CliRunner().invoke(app, [*args, "--reconstructor", "oracle"])
    assert r.exit_code == 0, r.output
    res = json.loads((out / "results.json").read_text())
    assert set(res["tasks"]) == {"cut", "sweep"} and res["overall"]["n"] == 2
    for t in res["tasks"].values():
        assert 0.0 <= t["selection"] <= 1.0 and 0.0 <= t["IoU"] <= 1.0
    # With the oracle reconstructor and oracle part masks, a correctly chosen tool's region is close.
    for line in (out / "episodes.jsonl").read_text().splitlines():
        rec = json.loads(line)
        if rec["selection"] == 1.0:
            assert rec["IoU"] > 0.5 and rec["SIM"] > 0.3 and rec["AUC"] > 70
    assert (out / "chart.png").read_bytes()[:4] == b"\x89PNG"
    assert "| cut |" in (out / "table.md").read_text()
    before = (out / "episodes.jsonl").read_text()
    r = CliRunner().invoke(app, [*args, "--reconstructor", "oracle"])  # resumes: nothing re-run
    assert r.exit_code == 0 and (out / "episodes.jsonl").read_text() == before
    r = CliRunner().invoke(app, ["bench", "grounding-2d", "--out", str(out), "--tasks", "juggle"])
    assert r.exit_code == 2 and "unknown task type" in r.output


def test_bench_settings_refuse_bad_arguments():
    with pytest.raises(ValueError, match="scenes must be in"):
        BenchSettings(scenes=0)
    assert np.isclose(BenchSettings().scenes, 20)
