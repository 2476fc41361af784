"""The physics benchmark end to end on a tiny scene set, and the simulate stage through the stage graph."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("sapien")

from services.benchmarks.sim import SimBenchSettings, build_scene_set, run

pytestmark = pytest.mark.slow


def test_scene_set_admission_benchmark_run_and_resume(tmp_path):
    sset = tmp_path / "scenes.json"
    doc = build_scene_set(sset, ("pound",), per_task=1, first_seed=1, max_seeds=4)
    assert doc["admitted"] == {"pound": 1} and doc["scenes"][0]["tools_ok"]
    built = json.loads(sset.read_text())["built_with"]
    assert built["method"] == "oracle" and built["physics"]["joint_friction"] == 0.0
    # a build of another task keeps this one's count (tries one seed of sweep, admitted or not)
    more = build_scene_set(sset, ("sweep",), per_task=1, first_seed=0, max_seeds=1)
    assert more["admitted"]["pound"] == 1 and set(more["admitted"]) == {"pound", "sweep"}
    assert [x for x in more["scenes"] if x["task"] == "pound"] == doc["scenes"]
    cfg = SimBenchSettings(("oracle", "random-tool"), ("pound",), scenes=1, trials=1, scene_set=sset)
    out = tmp_path / "run"
    summary = run(out, cfg)
    assert summary["methods"]["oracle"]["pound"]["success"] == 1.0  # admitted means the oracle succeeded
    assert set(summary["methods"]) == {"oracle", "random-tool"} and summary["mode"] == "attached"
    res = json.loads((out / "results.json").read_text())
    assert 0.0 <= res["methods"]["random-tool"]["average"] <= 1.0 and "pound_min_depth" in res["thresholds"]
    assert "| oracle |" in (out / "table.md").read_text() and (out / "chart.png").exists()
    assert (out / "pictures" / "oracle-pound-1.png").exists() and (
        out / "pictures" / "oracle-pound-1.gif"
    ).exists()
    before = (out / "episodes.jsonl").read_text()
    run(out, cfg)  # resumes: nothing re-run
    assert (out / "episodes.jsonl").read_text() == before


def test_a_rejected_seed_is_skipped_on_a_rebuild_unless_retried(tmp_path):
    sset = tmp_path / "scenes.json"
    # pound seed 0 offers only a book lying flat: no Panda grasp clears the table, so it is rejected
    doc = build_scene_set(sset, ("pound",), per_task=1, first_seed=0, max_seeds=1)
    assert doc["rejected"] == {"pound": [0]} and doc["tried"] == {"pound": 1} and doc["scenes"] == []
    again = build_scene_set(sset, ("pound",), per_task=1, first_seed=0, max_seeds=1)
    assert again["tried"] == {"pound": 1}  # skipped
    retried = build_scene_set(sset, ("pound",), per_task=1, first_seed=0, max_seeds=1, retry_rejected=True)
    assert retried["tried"] == {"pound": 2} and retried["rejected"] == {"pound": [0]}  # tried again, once


def test_a_recheck_drops_an_admitted_scene_the_oracle_no_longer_solves(tmp_path):
    """A set built under another planner may hold scenes today's cannot solve: ``recheck`` runs the oracle
    on them again, drops those it fails, records them, and leaves other tasks' scenes alone."""
    import json

    sset = tmp_path / "scenes.json"
    build_scene_set(sset, ("pound",), per_task=1, first_seed=0, max_seeds=1)  # seed 0 rejected (a flat book)
    doc = json.loads(sset.read_text())
    # As if an older planner had admitted seed 0 with its book, and seed 1 of cut with a knife.
    doc["scenes"] = [
        {"task": "pound", "seed": 0, "target": "peg", "tools_ok": ["book"]},
        {"task": "cut", "seed": 1, "target": "cake", "tools_ok": ["knife"]},
    ]
    doc["rejected"] = {}
    sset.write_text(json.dumps(doc))
    out = build_scene_set(sset, ("pound",), per_task=1, first_seed=0, max_seeds=1, recheck=True)
    assert out["rechecked"] == {"pound": {"kept": 0, "dropped": [0]}}
    assert out["rejected"]["pound"] == [0] and out["tried"] == {"pound": 1}  # not tried again as a new seed
    assert out["scenes"] == [{"task": "cut", "seed": 1, "target": "cake", "tools_ok": ["knife"]}]
    assert out["admitted"] == {"pound": 0, "cut": 1}


def test_a_pour_scene_with_a_closed_kettle_is_not_admitted(tmp_path):
    """The pour check cannot judge a lidded kettle (its content would leave by the spout, which the simulated
    content does not pass): a scene where one is acceptable is rejected before any episode, with the
    reason; one whose acceptable tools are open vessels is judged."""
    from services.benchmarks.sim import scene_of, unjudgeable
    from services.simulator.physics.tasks import TaskThresholds

    th = TaskThresholds()
    kettle = next(
        s
        for s in (scene_of("pour", k) for k in range(40))
        if any(a["category"] == "kettle" for a in s.acceptable_tools())
    )
    assert "kettle has no open cavity" in unjudgeable(kettle, th)
    mug = next(
        s
        for s in (scene_of("pour", k) for k in range(40))
        if {a["category"] for a in s.acceptable_tools()} <= {"mug", "bottle", "cup"}
    )
    assert unjudgeable(mug, th) is None
    sset = tmp_path / "scenes.json"
    doc = build_scene_set(sset, ("pour",), per_task=1, first_seed=kettle.seed, max_seeds=1)
    assert doc["rejected"] == {"pour": [kettle.seed]} and doc["scenes"] == []


def test_bad_benchmark_requests_name_the_problem():
    with pytest.raises(
        ValueError, match=r"unknown method.*available: oracle, random-tool, pipeline, single-view"
    ):
        SimBenchSettings(("dance",))
    with pytest.raises(ValueError, match="unknown task"):
        SimBenchSettings(tasks=("stir",))
    with pytest.raises(ValueError, match="scenes must be in"):
        SimBenchSettings(scenes=0)


def test_a_ground_request_with_simulate_executes_its_plan_in_physics(tmp_path):
    from services.common.schemas import GroundRequest
    from services.common.settings import Settings
    from services.pipeline.runner import context_for, run_embedded

    ctx = context_for(Settings(broker_url=None, artifacts_dir=tmp_path / "art"))
    req = GroundRequest(
        scene={"task": "pound", "seed": 1}, options={"reconstructor": "oracle", "simulate": True}
    )
    job = run_embedded(ctx, req.record())
    assert job["status"] == "succeeded", job["error"]
    r = job["result"]
    sim = r["simulation"]
    assert r["plan"]["success"] and sim["mode"] == "attached" and sim["execution"]["grasp_ok"]
    assert sim["success"] and sim["flags"]["driven_down"] and sim["measures"]["depth_m"] >= 0.005
    assert "simulate" in r["timings"]


def test_the_committed_scene_set_still_passes_its_oracle(tmp_path):
    """The short CI version of the physics benchmark: the oracle on the first two admitted scenes of every
    task of the committed set (10 scenes, 1 method). Every task succeeds at least once and 9 of the 10
    succeed, as they did when the set was built — a physics, planner or task-check regression shows here.
    One miss is allowed: the pan on pour scene 0 lands exactly the 90 % needed (18 of 20 spheres) on this
    machine kind with the v6 set (on v5 it landed 75 % though it passed where the set was built); a pour
    that marginal moves between machines, and planning is wall-time limited."""
    cfg = SimBenchSettings(("oracle",), scenes=2, trials=1)
    summary = run(tmp_path / "run", cfg)
    per = summary["methods"]["oracle"]
    by_task = {t: per[t] for t in cfg.tasks}
    assert all(per[t]["success"] >= 0.5 for t in cfg.tasks), by_task
    assert per["average"] >= 0.9, by_task


def test_a_pipeline_episode_leaves_no_artifacts_unless_asked(tmp_path):
    def files(out):
        return [p for p in (out / "artifacts").glob("??/*") if p.suffix != ".type"]

    for keep in (False, True):
        out = tmp_path / f"keep-{keep}"
        cfg = SimBenchSettings(("pipeline",), ("pound",), scenes=1, trials=1, keep_artifacts=keep)
        summary = run(out, cfg)
        (rec,) = [json.loads(x) for x in (out / "episodes.jsonl").read_text().splitlines()]
        assert rec["method"] == "pipeline" and "success" in rec
        if keep:
            assert len(files(out)) > 10 and summary["artifacts"] == "kept in artifacts/"
        else:  # the record and the pictures stay; masks, meshes and regions go
            assert files(out) == [] and summary["artifacts"].startswith("removed after each episode")
            assert all((out / p).exists() for p in rec.get("pictures", []))


def test_a_thin_rod_lying_on_the_table_is_held_by_its_planned_grasp():
    """A 5 mm chopstick lying flat (lift scene 30), grasped from above as the planner plans it on its
    ground-truth parts: in the friction-only mode both fingers push on it (≥ 5 N each) and it stays in the
    hand (under 5° and 5 mm of slip). At the world's default 20 solver iterations it squeezed out through a
    finger and the fingers closed on nothing (``PhysicsSettings.tool_position_iterations``)."""
    from services.benchmarks.sim import plan_with_truth, scene_of
    from services.simulator.physics.episode import run_episode

    scene = scene_of("lift", 30)
    plan = plan_with_truth(scene, "chopstick", "chopstick", "chopstick", 0, 10.0)
    assert plan["success"], plan.get("failure")
    rec = run_episode(
        scene, plan, "chopstick", scene.target.category, "chopstick", "chopstick", "handle", mode="physical"
    )
    ex = rec["execution"]
    assert ex["grasp_ok"] and min(ex["grasp_forces"]) >= 5.0, ex
    assert ex["slip_deg"] < 5.0 and ex["slip_m"] < 0.005, ex
