"""The closed loop through the embedded executor: a failed choice goes back to select with its reason,
bounded, visible in events and in ``result.selection.attempts``, idempotent per attempt."""

import pytest

from services.common.jobs import MemoryJobStore
from services.common.schemas import GroundRequest, GroundResult
from services.common.settings import Settings
from services.pipeline.graph import next_step
from services.pipeline.runner import context_for, load_state, run_embedded, run_inline, run_stage

pytestmark = pytest.mark.slow
# Scene-kit cut scene whose first choice (the knife) fails its feasibility check (3001 did until the cut
# skill improved; 3016 found by searching 3002-3026 with these options).
SCENE = {"task": "cut", "seed": 3016}


def _request(**options) -> dict:
    # Every fused point kept (region_voxel 0): the regions bench/closed_loop.py found the knife failing on.
    opts = {"reconstructor": "oracle", "points_per_region": 0, "masks": False, "region_voxel": 0.0, **options}
    return GroundRequest(scene=SCENE, options=opts).record()


def _ctx(tmp_path):
    return context_for(Settings(broker_url=None, artifacts_dir=tmp_path / "a"))


def test_a_failed_choice_is_re_selected_with_its_reason(tmp_path):
    job = run_embedded(_ctx(tmp_path), _request(attempts=3, plan_timeout=60.0))  # a loaded machine's budget
    assert job["status"] == "succeeded", job["error"]
    r = GroundResult.model_validate(job["result"])
    tried = r.selection.attempts
    # The knife fails; the next choices are tried until one plans. How many that takes depends on how many
    # (grasp, variant) pairs the planner's time budget covers on this machine (the chopstick plans on some
    # machines and not on others), so the count is 2 or 3, each failure with its reason.
    assert 2 <= len(tried) <= 3 and tried[-1].outcome == "planned", tried
    assert all(a.outcome == "failed" and a.stage in ("feasibility", "plan") and a.reason for a in tried[:-1])
    assert tried[0].tool == "knife" and len({a.tool for a in tried}) == len(tried)
    assert tried[-1].tool == r.selection.tool != "knife" and r.plan["success"]
    assert any("closed loop: attempt 1 (knife" in w for w in r.warnings)
    stages = [e["stage"] for e in job["events"] if e["type"] == "stage_start"]
    n = len(tried)
    assert f"select@{n}" in stages and f"feasibility@{n}" in stages and f"select@{n + 1}" not in stages
    # Open loop: the same scene keeps its first choice, and says why it has no plan.
    job1 = run_embedded(_ctx(tmp_path), _request(attempts=1), job_id="open")
    r1 = job1["result"]
    assert [a["tool"] for a in r1["selection"]["attempts"]] == ["knife"]
    assert r1["plan"] is None or not r1["plan"]["success"]


def test_every_choice_failing_ends_with_each_attempt_and_its_reason(tmp_path, monkeypatch):
    monkeypatch.setenv("FEASIBILITY_CUT_MAX_THICKNESS", "0.0001")  # no tool is thin enough to cut
    job = run_embedded(_ctx(tmp_path), _request(attempts=3))
    assert job["status"] == "succeeded", job["error"]
    tried = job["result"]["selection"]["attempts"]
    assert len(tried) == 3 and all(a["outcome"] == "failed" for a in tried)
    assert len({a["tool"] for a in tried}) == 3
    codes = {"no_grasp", "no_antipodal_pair", "unreachable", "function_geometry"}
    assert all(a["stage"] == "feasibility" and a["code"] in codes and a["reason"] for a in tried)
    assert any(a["code"] == "function_geometry" and "thick" in a["reason"] for a in tried)
    # The last choice failed its check: planned only when it was found unreachable (the planner searches
    # more pairs than the check); a tool without a grasp or without the shape is never planned.
    last = tried[-1]
    assert (job["result"]["plan"] is not None) == (last["code"] == "unreachable")
    # More attempts than tools: the reasoner runs out and the job fails naming every attempt.
    job = run_embedded(_ctx(tmp_path), _request(attempts=10), job_id="all")
    assert job["status"] == "failed"
    assert "no other tool to try after attempt 1:" in job["error"] and "attempt 2:" in job["error"]


class _NoFinish(MemoryJobStore):
    """Keeps a job running after its result is assembled, so its tasks can be 'redelivered'."""

    def finish(self, job_id, status, result=None, error=None):
        if status == "succeeded":
            self.result = result
            return True
        return super().finish(job_id, status, result, error)


def test_a_redelivered_task_of_an_attempt_redoes_nothing(tmp_path):
    ctx, store = _ctx(tmp_path), _NoFinish()
    # A wide planner budget (plan_timeout): the premise below must not depend on how loaded the machine is.
    store.create("j", _request(attempts=3, plan_timeout=60.0))
    run_inline(ctx, store, "j")
    tried = store.result["selection"]["attempts"]  # 2 or 3: see the first test
    assert len(tried) >= 2 and tried[0]["tool"] == "knife", tried  # the premise: the knife fails first
    # Every attempt but the last failed (that is why the next one ran). Whether the last one planned is up
    # to the RRT budget (wall-clock) and is the first test's concern, not this one's.
    assert all(a["outcome"] == "failed" for a in tried[:-1]), tried
    n_events = len(store.events("j"))
    first = store.outputs("j")["select"]
    second = store.outputs("j")["select@2"]
    assert first["selection"]["tool"] == "knife" and second["selection"]["tool"] != "knife", (first, second)
    # The target stayed: attempt 2 reused its mesh and views; the new tool got its own.
    outs = store.outputs("j")
    assert outs["reconstruct@2/target"] == outs["reconstruct/target"]
    assert outs["register@2/target"] == outs["register/target"]
    assert outs["reconstruct@2/tool"]["mesh"] != outs["reconstruct/tool"]["mesh"]
    # Attempt 2's select and attempt 1's feasibility arrive again: stored outputs, no stage re-runs.
    assert run_stage(ctx, store, "j", "select", attempt=2) == second
    assert run_stage(ctx, store, "j", "select", attempt=1) == first
    assert run_stage(ctx, store, "j", "feasibility", attempt=1) == store.outputs("j")["feasibility"]
    assert len(store.events("j")) == n_events, store.events("j")[n_events:]
    # The graph loops back from attempt 1's verdict to attempt 2's select, and not beyond the bound.
    st1 = load_state(store, "j", 1)
    step = next_step("feasibility" if not st1.has("plan") else "plan", st1)
    assert step is not None and (step[0].name, step[1]) == ("select", 2), step
    assert load_state(store, "j").attempt == len(tried), tried
