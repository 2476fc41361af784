"""The physics benchmark's shared vocabulary: methods, the versioned scene set, episode records and their
summary (success per method and task ± std over trials, failures by stage, times, the paper's Table 3
shape). Light on purpose (json, numpy): the gateway reads benchmark progress with it, the simulator worker
writes episode records with it, ``services.benchmarks`` runs episodes in-process with it.

An **episode record** is a dict: ``task``, ``mode``, ``success``, ``flags``, ``measures``,
``failure_stage`` (one of ``FAILURE_STAGES`` when it failed), ``failure`` (why), ``execution``; the
benchmark adds ``method``, ``seed``, ``trial``, ``episode_s`` and, where known, ``tool``, ``timings``,
``planning_s``, ``seconds`` (physics), ``pictures``.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from services.common.errors import InvalidInputError
from services.common.vocab import PLANNED_TASKS

METHODS = ("oracle", "random-tool", "pipeline", "single-view", "icp-oneshot")
DIRECT_METHODS = ("oracle", "random-tool", "icp-oneshot")  # one episode = plan + physics, no stage graph
PIPELINE_METHODS = {"pipeline": {}, "single-view": {"grounding": "single-view"}}  # their job options
FAILURE_STAGES = (
    "wrong tool",
    "region off",
    "no grasp",
    "no motion plan",
    "grasp lost",
    "task criterion unmet",
    "pipeline",
    "episode",
    "lost",
)
# Built by ``grow2 bench sim-scenes`` (package data, so a service image has it).
# v2: built with frictionless arm joints (PhysicsSettings.joint_friction); v3: v2 rechecked and topped up
# under the planner that keeps contact motions on their straight path (v2 admitted plans that strayed);
# v4: built afresh for pour on real cavities (v3's kettle and bottle "content" sat on their outside).
# v5: built afresh after objects were stood on their stable facet (`shapes.rest_rotation`): v4 laid a
# ladle, mallet, whisk, screwdriver or chopstick off its rest, and physics tipped or rolled it (up to 43 mm)
# before the robot moved. v6: built afresh for touches that push or nearly (TaskThresholds.
# touch_max_separation), the tool's body at 60 solver iterations (thin rods stay in the fingers) and the
# sweep pushing at the middle of the target's fitted face.
SCENE_SET_VERSION = 6
SCENE_SET = Path(__file__).resolve().parent / "assets" / f"scenes-v{SCENE_SET_VERSION}.json"


def load_scene_set(path: Path = SCENE_SET) -> dict:
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError("scene_set", f"{path}: no such file (build it with `grow2 bench sim-scenes`)")
    return json.loads(path.read_text())


def scene_entries(
    tasks: list[str] | tuple[str, ...], scenes: int, path: Path = SCENE_SET
) -> dict[str, list[dict]]:
    """The set's first ``scenes`` entries of each task; InvalidInputError (field ``scenes``) when fewer."""
    doc = load_scene_set(path)
    out = {}
    for t in tasks:
        es = [s for s in doc["scenes"] if s["task"] == t]
        if len(es) < scenes:
            raise InvalidInputError(
                "scenes", f"the scene set {Path(path).name} has {len(es)} {t} scenes, asked for {scenes}"
            )
        out[t] = es[:scenes]
    return out


def failed_episode(task: str, mode: str, stage: str, reason: str) -> dict:
    """The record of an episode that never reached physics (wrong tool, no region, no plan…)."""
    return {
        "task": task,
        "mode": mode,
        "success": False,
        "flags": {},
        "measures": {},
        "failure_stage": stage,
        "failure": reason,
        "execution": None,
    }


def plan_failure_stage(plan: dict | None) -> str:
    why = (plan or {}).get("failure") or ""
    return "no grasp" if "no collision-free grasp" in why else "no motion plan"


def pipeline_body(task: str, seed: int, trial: int, mode: str, options: dict) -> dict:
    """The ground request of a pipeline-method episode (plan, then simulate in ``mode``)."""
    return {
        "scene": {"task": task, "seed": seed},
        "options": {"plan": True, "simulate": True, "simulate_mode": mode, "seed": trial, **options},
    }


def pipeline_record(job: dict, task: str, mode: str) -> dict:
    """The episode record of an ended pipeline job: its ``result.simulation`` with the tool, timings and
    failure stage (wrong tool, region off, no grasp, no motion plan, grasp lost, task criterion unmet)."""
    if job["status"] != "succeeded":
        return failed_episode(task, mode, "pipeline", job.get("error") or job["status"])
    res = job["result"]
    tool = res["selection"]["tool"]
    acceptable = set(res.get("answer_key", {}).get("acceptable_tools", []))
    sim = res.get("simulation") or failed_episode(task, mode, "plan", "no simulation")
    rec = dict(sim) | {"tool": tool, "timings": res.get("timings", {})}
    # The closed loop's attempts, short: which tool and parts each tried and why it failed (if it did).
    rec["attempts"] = [
        {k: a.get(k) for k in ("tool", "function_part", "outcome", "stage", "code", "reason") if a.get(k)}
        for a in res["selection"].get("attempts", [])
    ]
    if not rec["success"]:
        if tool not in acceptable:
            rec["failure_stage"] = "wrong tool"
        elif len(res["regions"]) < 3:
            rec["failure_stage"] = "region off"
        elif not (res.get("plan") or {}).get("success"):
            rec["failure_stage"] = plan_failure_stage(res.get("plan"))
        elif (sim.get("execution") or {}).get("failure"):
            rec["failure_stage"] = "grasp lost"
        else:
            rec.setdefault("failure_stage", "task criterion unmet")
    return rec


def _mean(xs: list[float]) -> float:
    return float(np.mean(xs)) if xs else float("nan")


def summarise(
    records: list[dict],
    methods: tuple[str, ...] | list[str],
    tasks: tuple[str, ...] | list[str],
    trials: int,
    mode: str,
    scenes: int,
    thresholds: dict,
) -> dict:
    """Per method and task: mean success over trials (each trial's rate over its scenes) ± std; the
    average over tasks; failures by stage; mean time per episode split into pipeline / planning / physics.
    A task with no finished episode yet is NaN."""
    out_methods: dict = {}
    failures: dict = {}
    times: dict = {}
    for m in methods:
        per: dict = {}
        for t in tasks:
            rs = [r for r in records if r["method"] == m and r["task"] == t]
            rates = [_mean([r["success"] for r in rs if r["trial"] == k]) for k in range(trials)]
            rates = [x for x in rates if np.isfinite(x)]
            per[t] = {
                "success": _mean(rates),
                "std": float(np.std(rates)) if rates else float("nan"),
                "n": len(rs),
            }
        done = [per[t]["success"] for t in tasks if np.isfinite(per[t]["success"])]
        per["average"] = _mean(done) if len(done) == len(tasks) else float("nan")
        out_methods[m] = per
        rs = [r for r in records if r["method"] == m]
        f: dict[str, int] = defaultdict(int)
        for r in rs:
            if not r["success"]:
                f[r.get("failure_stage", "task criterion unmet")] += 1
        failures[m] = dict(f)
        times[m] = {
            "episode_s": _mean([r["episode_s"] for r in rs]),
            "physics_s": _mean([r.get("seconds", 0.0) for r in rs]),
            "planning_s": _mean([r.get("planning_s", (r.get("timings") or {}).get("plan", 0.0)) for r in rs]),
        }
    return {
        "methods": out_methods,
        "failures": failures,
        "times": times,
        "mode": mode,
        "trials": trials,
        "scenes_per_task": scenes,
        "thresholds": thresholds,
    }


def _pct(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{100 * x:.1f}"


def table(summary: dict) -> str:
    """The paper's Table 3 shape: success (%) per task ± std over trials, and the average."""
    tasks = [t for t in PLANNED_TASKS if t in next(iter(summary["methods"].values()))]
    head = "| Method | " + " | ".join(t.capitalize() for t in tasks) + " | Average |"
    lines = [
        f"Physics success rates (%), {summary['mode']} mode, {summary['scenes_per_task']} scenes per task, "
        f"{summary['trials']} trial(s); ± std over trials.\n",
        head,
        "|" + "---|" * (len(tasks) + 2),
    ]
    for m, per in summary["methods"].items():
        cells = [f"{_pct(per[t]['success'])} ± {_pct(per[t]['std'])}" for t in tasks]
        lines.append(f"| {m} | " + " | ".join(cells) + f" | {_pct(per['average'])} |")
    lines.append(
        "\nFailures by stage: " + "; ".join(f"{m}: {dict(f)}" for m, f in summary["failures"].items())
    )
    if summary.get("pictures"):
        links = ", ".join(f"[{k}]({v[0]}) ([gif]({v[1]}))" for k, v in summary["pictures"].items())
        lines.append("\nEpisode pictures (key frames): " + links)
    return "\n".join(lines) + "\n"


def finite(obj):
    """``obj`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj
