import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from services.cli import app
from services.common.schemas import GroundRequest
from services.common.settings import Settings
from services.pipeline.graph import STAGES
from services.pipeline.runner import context_for, run_embedded
from services.simulator.scene import sample_scene

pytestmark = pytest.mark.slow


def _run(tmp_path, **options) -> tuple[dict, list[dict]]:
    ctx = context_for(Settings(broker_url=None, artifacts_dir=tmp_path / "a"))
    req = GroundRequest(
        scene={"task": "pound", "seed": 2, "occlusion": 0.3}, options={"reconstructor": "oracle", **options}
    )
    job = run_embedded(ctx, req.record())
    assert job["status"] == "succeeded", job["error"]
    return job["result"], job["events"]


def test_embedded_pipeline_grounds_and_plans_a_scene(tmp_path):
    s = sample_scene("pound", 2, occlusion=0.3)
    r, events = _run(tmp_path)
    sel = r["selection"]
    assert sel["tool"] in r["answer_key"]["acceptable_tools"] and sel["target"] == s.target.category
    assert set(r["regions"]) == {"tool_grasp", "tool_function", "target_function"}
    # The target's head region sits at the top of the peg, in the world frame.
    head = r["regions"]["target_function"]["centroid_world"]
    assert abs(head[2] - s.target.world_vertices()[:, 2].max()) < 0.01
    assert r["plan"]["success"] and r["plan"]["trajectory"]["positions"]
    assert r["backends"]["reasoner"] == "knowledge" and "oracle" in r["backends"]["segmenter"]
    ran = {st.name for st in STAGES} - {"simulate"}  # simulate runs only with options.simulate
    assert set(r["timings"]) == ran and all(v >= 0 for v in r["timings"].values())
    ends = [(e["stage"], e.get("item")) for e in events if e["type"] == "stage_end"]
    assert len(ends) == len(set(ends)) and ("list_parts", sel["tool"]) in ends
    # Same request, same answer.
    r2, _ = _run(tmp_path)
    assert r2["selection"] == sel and r2["regions"].keys() == r["regions"].keys()
    # Equal up to the order of parallel float reductions (OpenMP in the renderer): 0.1 mm, far below what a
    # surface point is for; a different region would be off by millimetres.
    np.testing.assert_allclose(
        r2["regions"]["tool_function"]["centroid_world"],
        r["regions"]["tool_function"]["centroid_world"],
        rtol=0,
        atol=1e-4,
    )


def test_grow2_demo_writes_result_overlay_and_html(tmp_path):
    res = CliRunner().invoke(app, ["demo", "--out", str(tmp_path), "--no-plan"])
    assert res.exit_code == 0, res.output
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["selection"]["tool"] and result["regions"]
    assert (tmp_path / "overlay.png").stat().st_size > 10_000
    html = (tmp_path / "view.html").read_text()
    assert (
        "GROW² job viewer" in html and "THREE.WebGLRenderer" in html
    )  # the viewer (tests/pipeline/test_viewer.py)
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)  # self-contained
    bad = CliRunner().invoke(app, ["demo", "--out", str(tmp_path), "--reconstructor", "nerf"])
    assert bad.exit_code != 0 and "unknown reconstructor" in bad.output


def test_single_view_grounding_keeps_to_the_observed_surface(tmp_path):
    """options.grounding = single-view (the paper's ablation): every region point is an observed depth
    point of its object (nothing from the hidden side), and the multi-view region of the same part covers
    more of the true part's area."""
    from scipy.spatial import cKDTree

    from services.common.artifacts import ArtifactStore
    from services.common.geometry import point_map

    ctx = context_for(Settings(broker_url=None, artifacts_dir=tmp_path / "a"))
    body = {"scene": {"task": "pound", "seed": 2}, "options": {"reconstructor": "oracle", "plan": False}}
    single = run_embedded(
        ctx,
        GroundRequest.model_validate(
            body | {"options": body["options"] | {"grounding": "single-view"}}
        ).record(),
    )
    multi = run_embedded(ctx, GroundRequest.model_validate(body).record())
    assert single["status"] == multi["status"] == "succeeded", single["error"] or multi["error"]
    store = ArtifactStore(tmp_path / "a")
    obs = single["result"]["observation"]
    arr = store.get_arrays(obs["arrays"])
    from services.common.camera import Intrinsics

    pm = point_map(arr["depth"], Intrinsics(**obs["intrinsics"]))
    observed = pm[np.isfinite(pm).all(axis=-1)]
    tree = cKDTree(observed)
    for key, reg in single["result"]["regions"].items():
        pts = store.get_arrays(reg["artifacts"]["data"])["points"]
        assert len(pts) and tree.query(pts)[0].max() < 1e-9, key
        assert reg["area_m2"] < multi["result"]["regions"][key]["area_m2"], key
