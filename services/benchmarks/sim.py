"""The physics benchmark: methods run over a fixed, versioned set of scene-kit scenes, each episode's plan
executed in SAPIEN and checked (``services.simulator.physics``).

**Scene set** (``services/common/assets/scenes-v6.json``, built by ``grow2 bench sim-scenes``): per planned
task, scene seeds from ``first_seed`` on; a scene is admitted only when the ``oracle`` method succeeds in
physics with one of its acceptable tools when the set is built, and the task's check can judge every
acceptable tool in it (``unjudgeable``: no pour with a closed kettle); the tools that did are recorded, with
the thresholds and physics settings it was built with (a rebuild with other settings starts afresh). v4 was
built afresh for real cavities in pour: a walled, open bottle, no content where a vessel has no cavity,
small frictionless content, hollow parts' collision pieces that keep a bore open; v5 for objects that rest
where the scene kit puts them (``shapes.rest_rotation``); v6 for touches that push or nearly, the tool's
body at 60 solver iterations and the sweep pushing at the middle of the target's fitted face.

**Methods** (all with the same planner and physics):

- ``oracle``: the ground-truth part regions of the first admitted tool (upper bound);
- ``random-tool``: a uniformly chosen candidate tool (seeded per trial) with its ground-truth parts — its
  task-table parts when it is acceptable, else its ``handle`` (or first) part as the grasp and its largest
  other part as the function part (lower bound);
- ``pipeline``: the whole stage graph on the embedded default (or whatever backends this process is
  configured for), its plan executed;
- ``single-view``: the same with ``options.grounding = "single-view"`` (the paper's "w/o multi-view"
  ablation: parts segmented in the observed image only, back-projected through its depth);
- ``icp-oneshot``: the appendix's one-shot 3D matching baseline (``icp_oneshot``): the candidate whose
  complete cloud best fits the task's demonstration tool (FPFH + RANSAC + ICP), the demonstration's grasp
  and function regions carried over by the transform.

Every method plans on the true meshes of the objects for collisions except ``pipeline`` and
``single-view``, which use the reconstructed ones, as a job does.
Each episode (method × scene × trial) is one record in ``DIR/episodes.jsonl``, appended when it ends (a
rerun skips the ones there); ``DIR/results.json`` holds ``{"methods": {METHOD: {TASK: {"success", "std",
"n"}, "average"}}, "mode", "thresholds", "failures"}`` beside ``table.md`` and ``chart.png``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from services.benchmarks.sim_report import rss_mb, summarise, table
from services.common.episodes import (
    DIRECT_METHODS,
    METHODS,
    PIPELINE_METHODS,
    SCENE_SET,
    SCENE_SET_VERSION,
    failed_episode,
    pipeline_body,
    pipeline_record,
    scene_entries,
)
from services.common.episodes import plan_failure_stage as _failure_stage
from services.common.errors import InvalidInputError
from services.common.memory import trim_heap
from services.common.vocab import PLANNED_TASKS
from services.evaluation.report import bar_chart, write_json, write_text
from services.simulator.config import PhysicsSettings
from services.simulator.physics.episode import run_episode
from services.simulator.physics.tasks import TaskThresholds, get_task_check
from services.simulator.scene import Scene, SceneError
from services.simulator.stages import cached_scene
from services.simulator.task_table import get_task


def _world_mesh(o) -> trimesh.Trimesh:
    return trimesh.Trimesh(o.world_vertices(), o.mesh.faces, process=False)


def _region(o, part: str, n: int = 3000):
    from services.planner.skills import RegionGeometry

    faces = o.mesh.faces[o.mesh.face_part == o.mesh.part_names.index(part)]
    return RegionGeometry.from_faces(o.world_vertices(), faces, n)


def scene_of(task: str, seed: int) -> Scene:
    return cached_scene(task, seed, 0.0)


def guess_parts(o) -> tuple[str, str]:
    """(grasp, function) parts of a tool the task table does not list: the ``handle`` (or first part) and
    the largest other part (or the same when it has one)."""
    names = o.mesh.part_names
    grasp = "handle" if "handle" in names else names[0]
    others = [n for n in names if n != grasp]
    if not others:
        return grasp, grasp
    areas = o.mesh.part_areas()
    return grasp, max(others, key=lambda n: areas[names.index(n)])


def plan_with_truth(
    scene: Scene, tool_cat: str, grasp: str, function: str, seed: int, timeout: float
) -> dict:
    """The planner on ground-truth regions (world frame) of ``tool_cat`` and the target's task part."""
    tool = next(o for o in scene.objects if o.category == tool_cat)
    return plan_with_regions(scene, tool_cat, _region(tool, grasp), _region(tool, function), seed, timeout)


def plan_with_regions(scene: Scene, tool_cat: str, grasp, function, seed: int, timeout: float) -> dict:
    """The planner on the given grasp and function regions (``RegionGeometry``, world frame) of
    ``tool_cat``, the target's ground-truth task part, and the other objects as obstacles."""
    from services.planner.config import MotionSettings
    from services.planner.tool_use import plan_tool_use

    tool = next(o for o in scene.objects if o.category == tool_cat)
    tgt = scene.target
    tpart = get_task(scene.task).targets[tgt.category]
    others = [
        _world_mesh(o) for o in scene.objects if o.instance_id not in (tool.instance_id, tgt.instance_id)
    ]
    try:
        out = plan_tool_use(
            scene.task,
            _world_mesh(tool),
            _world_mesh(tgt),
            grasp,
            function,
            _region(tgt, tpart),
            others,
            motion=MotionSettings(timeout=timeout, seed=seed),
        )
    except InvalidInputError as exc:
        return {"success": False, "failure": str(exc), "trajectory": None}
    return out.to_dict()


def truth_episode(
    scene: Scene,
    tool_cat: str,
    mode: str,
    seed: int,
    timeout: float,
    th: TaskThresholds,
    frames: bool = False,
) -> dict:
    """Plan on the ground-truth parts of ``tool_cat`` and execute; the record names the tool (and, with
    ``frames``, carries the key frames for pictures)."""
    spec = get_task(scene.task)
    tool = next(o for o in scene.objects if o.category == tool_cat)
    if tool_cat in spec.tools:
        grasp, function = spec.tools[tool_cat].grasp_part, spec.tools[tool_cat].function_part
    else:
        grasp, function = guess_parts(tool)
    t = time.perf_counter()
    plan = plan_with_truth(scene, tool_cat, grasp, function, seed, timeout)
    t_plan = time.perf_counter() - t
    rec = _execute(scene, plan, tool_cat, grasp, function, mode, th, frames)
    return rec | {"tool": tool_cat, "planning_s": round(t_plan, 3)}


def _execute(scene, plan, tool_cat, grasp, function, mode, th, frames) -> dict:
    """Run a found plan in physics (or record why there is none), with the failure stage named."""
    if not plan.get("success"):
        return failed_episode(scene.task, mode, _failure_stage(plan), plan.get("failure") or "no plan")
    tpart = get_task(scene.task).targets[scene.target.category]
    rec = run_episode(
        scene,
        plan,
        tool_cat,
        scene.target.category,
        function,
        grasp,
        tpart,
        mode,
        thresholds=th,
        frames=frames,
    )
    if not rec["success"]:
        ex = rec.get("execution") or {}
        rec["failure_stage"] = "grasp lost" if ex.get("failure") else "task criterion unmet"
    return rec


def icp_episode(
    scene: Scene, mode: str, seed: int, timeout: float, th: TaskThresholds, frames: bool = False
) -> dict:
    """The one-shot ICP baseline (``services.benchmarks.icp_oneshot``): the candidate whose complete cloud
    best fits the task's demonstration tool, with the demonstration's regions carried over; planned on those
    regions and executed. The physics check scores the parts the carried regions mostly cover."""
    from services.benchmarks import icp_oneshot as icp
    from services.planner.skills import RegionGeometry

    t = time.perf_counter()
    demo, dgrasp, dfunc = icp.demonstration(scene.task)
    clouds, matches = {}, []
    for o in scene.objects:
        if o.role != "candidate":
            continue
        clouds[o.category] = icp.Cloud.sample(
            _world_mesh(o), o.mesh.part_names, o.mesh.face_part, 4000, seed + o.instance_id
        )
        matches.append(icp.match(demo, clouds[o.category], o.category, seed))
    best = max(matches, key=lambda m: (m.score, -m.rmse))
    cloud = clouds[best.category]
    gi = icp.carry(demo, dgrasp, best.T, cloud, best.threshold)
    fi = icp.carry(demo, dfunc, best.T, cloud, best.threshold)
    grasp, function = icp.majority(cloud.part[gi]), icp.majority(cloud.part[fi])
    t_match = time.perf_counter() - t
    t = time.perf_counter()
    plan = plan_with_regions(
        scene,
        best.category,
        RegionGeometry.from_points(cloud.points[gi], cloud.normals[gi]),
        RegionGeometry.from_points(cloud.points[fi], cloud.normals[fi]),
        seed,
        timeout,
    )
    t_plan = time.perf_counter() - t
    rec = _execute(scene, plan, best.category, grasp, function, mode, th, frames)
    acceptable = {a["category"] for a in scene.acceptable_tools()}
    spec = get_task(scene.task).tools.get(best.category)
    if not rec["success"]:
        if best.category not in acceptable:
            rec["failure_stage"] = "wrong tool"
        elif (
            spec is not None
            and spec.function_part != function
            and rec["failure_stage"]
            not in (
                "no grasp",
                "no motion plan",
            )
        ):
            rec["failure_stage"] = "region off"
    return rec | {
        "tool": best.category,
        "parts": {"grasp": grasp, "function": function},
        "matches": {m.category: round(m.score, 3) for m in matches},
        "planning_s": round(t_plan, 3),
        "timings": {"matching": round(t_match, 3)},
    }


@dataclass
class SimBenchSettings:
    methods: tuple[str, ...] = ("oracle",)
    tasks: tuple[str, ...] = PLANNED_TASKS
    scenes: int = 20
    trials: int = 3
    mode: str = "attached"
    plan_timeout: float = 10.0
    options: dict = field(default_factory=dict)  # the pipeline's job options (e.g. reconstructor)
    scene_set: Path = SCENE_SET
    keep_artifacts: bool = False  # a pipeline episode's artifacts stay in out/artifacts (else removed)

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown method(s) {bad}; available: {', '.join(METHODS)}")
        bad = [t for t in self.tasks if t not in PLANNED_TASKS]
        if bad:
            raise ValueError(f"unknown task(s) {bad}; one of {', '.join(PLANNED_TASKS)}")
        if not 1 <= self.scenes <= 100 or not 1 <= self.trials <= 10:
            raise ValueError("scenes must be in [1, 100] and trials in [1, 10]")
        if self.mode not in ("attached", "physical"):
            raise ValueError(f"mode must be attached or physical, got {self.mode!r}")


def unjudgeable(scene: Scene, th: TaskThresholds) -> str | None:
    """Why the task's physics check cannot judge one of the scene's acceptable tools (``TaskCheck.
    cannot_judge``: a pour with a closed kettle), or None. Such a scene is not admitted."""
    check = get_task_check(scene.task, th)
    for acc in scene.acceptable_tools():
        why = check.cannot_judge(scene.objects[acc["object_id"] - 1].mesh)
        if why:
            return why
    return None


def _admitted(doc: dict) -> dict[str, int]:
    """Admitted scenes per task, over every task of the set (a build of some tasks keeps the others')."""
    names = [t for t in PLANNED_TASKS if t in doc["tried"] or any(x["task"] == t for x in doc["scenes"])]
    return {t: sum(x["task"] == t for x in doc["scenes"]) for t in names}


def build_scene_set(
    out: Path,
    tasks: tuple[str, ...] = PLANNED_TASKS,
    per_task: int = 20,
    first_seed: int = 0,
    max_seeds: int = 200,
    mode: str = "attached",
    timeout: float = 10.0,
    progress: Callable[[str], None] | None = None,
    retry_rejected: bool = False,
    recheck: bool = False,
) -> dict:
    """Admit scenes whose oracle succeeds in physics (see the module docstring); writes ``out`` (JSON) after
    every scene tried, so an interrupted build keeps what it admitted and a rerun continues from it. A
    rerun skips the seeds it rejected, unless ``retry_rejected`` (``tasks``' rejected seeds are tried again:
    what ``built_with`` does not record, such as a planner change, may admit them now). ``recheck`` runs the
    oracle again on ``tasks``' admitted scenes first, on every acceptable tool: ``tools_ok`` becomes the
    tools that succeed now (one that no longer does leaves it, one that now does joins it), a scene left
    with none is moved to the rejected seeds (its seat refilled by the next seeds), and
    ``rechecked`` records per task how many scenes were kept and which seeds were dropped."""
    th = TaskThresholds()
    built_with = {
        "method": "oracle",
        "mode": mode,
        "plan_timeout": timeout,
        "thresholds": th.to_dict(),
        "physics": PhysicsSettings().to_dict(),
    }
    doc = {"version": SCENE_SET_VERSION, "built_with": built_with, "tried": {}, "rejected": {}, "scenes": []}
    if Path(out).is_file():
        old = json.loads(Path(out).read_text())
        if old.get("built_with") == built_with:
            doc = old | {"rejected": old.get("rejected", {})}
    doc["version"] = SCENE_SET_VERSION
    if retry_rejected:
        doc["rejected"] = {t: v for t, v in doc["rejected"].items() if t not in tasks}
    t0 = time.perf_counter()
    if recheck:
        _recheck(doc, tasks, mode, timeout, th, out, progress)
    for task in tasks:
        seen = {s["seed"] for s in doc["scenes"] if s["task"] == task} | set(doc["rejected"].get(task, []))
        got = sum(s["task"] == task for s in doc["scenes"])
        seed = first_seed
        while got < per_task and seed < first_seed + max_seeds:
            if seed in seen:
                seed += 1
                continue
            doc["tried"][task] = doc["tried"].get(task, 0) + 1
            ok, why = [], None
            try:
                s = scene_of(task, seed)
                why = unjudgeable(s, th)
                if why is None:
                    ok = _oracle_tools(s, mode, timeout, th)
            except SceneError:
                pass
            if ok:
                doc["scenes"].append(
                    {"task": task, "seed": seed, "target": s.target.category, "tools_ok": ok}
                )
                got += 1
            else:
                doc["rejected"].setdefault(task, []).append(seed)
            doc["admitted"] = _admitted(doc)
            write_json(out, doc)
            if progress:
                verdict = "admitted " + ",".join(ok) if ok else f"rejected ({why})" if why else "rejected"
                progress(f"{task} seed {seed}: {verdict}")
            seed += 1
    doc["admitted"] = _admitted(doc)
    doc["seconds"] = round(doc.get("seconds", 0.0) + time.perf_counter() - t0, 1)
    write_json(out, doc)
    return doc


def _oracle_tools(s: Scene, mode: str, timeout: float, th: TaskThresholds) -> list[str]:
    """The acceptable tools of ``s`` with which the oracle (trial 0) succeeds, in the task table's order."""
    return [
        acc["category"]
        for acc in s.acceptable_tools()
        if truth_episode(s, acc["category"], mode, 0, timeout, th)["success"]
    ]


def _recheck(doc: dict, tasks, mode: str, timeout: float, th: TaskThresholds, out: Path, progress) -> None:
    """Run the oracle (trial 0) again on ``tasks``' admitted scenes of ``doc``, in place (see
    ``build_scene_set``), then write ``out``."""
    keep = []
    found = {t: {"kept": 0, "dropped": []} for t in tasks}  # this recheck's, not added to an earlier one's
    for entry in doc["scenes"]:
        if entry["task"] not in tasks:
            keep.append(entry)
            continue
        s = scene_of(entry["task"], entry["seed"])
        ok = [] if unjudgeable(s, th) else _oracle_tools(s, mode, timeout, th)
        rec = found[entry["task"]]
        if ok:
            keep.append(entry | {"tools_ok": ok})
            rec["kept"] += 1
        else:
            rec["dropped"].append(entry["seed"])
            doc["rejected"].setdefault(entry["task"], []).append(entry["seed"])
        if progress:
            progress(f"{entry['task']} seed {entry['seed']}: {'kept ' + ','.join(ok) if ok else 'dropped'}")
    doc["scenes"] = keep
    doc["rechecked"] = doc.get("rechecked", {}) | found
    doc["admitted"] = _admitted(doc)
    write_json(out, doc)


def direct_episode(
    method: str,
    scene: Scene,
    oracle_tool: str,
    mode: str,
    trial: int,
    timeout: float,
    th: TaskThresholds,
    frames: bool = False,
) -> dict:
    """One episode of a method in ``DIRECT_METHODS`` (``oracle_tool``: the scene set's first admitted
    tool); the record as ``truth_episode`` returns it."""
    if method == "oracle":
        return truth_episode(scene, oracle_tool, mode, trial, timeout, th, frames)
    if method == "icp-oneshot":
        return icp_episode(scene, mode, trial, timeout, th, frames)
    if method == "random-tool":
        rng = np.random.default_rng([scene.seed, trial, 7])
        cands = sorted(o.category for o in scene.objects if o.role == "candidate")
        return truth_episode(scene, cands[int(rng.integers(len(cands)))], mode, trial, timeout, th, frames)
    raise ValueError(f"{method!r} is not a direct method ({', '.join(DIRECT_METHODS)})")


def _pipeline_episode(
    ctx, scene: Scene, entry: dict, cfg: SimBenchSettings, trial: int, extra: dict | None = None
) -> dict:
    from services.common.schemas import GroundRequest
    from services.pipeline.runner import run_embedded

    body = pipeline_body(entry["task"], entry["seed"], trial, cfg.mode, {**cfg.options, **(extra or {})})
    job = run_embedded(
        ctx, GroundRequest.model_validate(body).record(), f"sim-{entry['task']}-{entry['seed']}-{trial}"
    )
    return pipeline_record(job, entry["task"], cfg.mode)


def run(out: Path, cfg: SimBenchSettings, progress: Callable[[str], None] | None = None) -> dict:
    """Run every (method, scene, trial) episode not yet in ``out/episodes.jsonl`` and summarise."""
    from services.common.settings import Settings
    from services.pipeline.runner import context_for

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    entries = scene_entries(cfg.tasks, cfg.scenes, cfg.scene_set)
    episodes = out / "episodes.jsonl"
    done = {}
    if episodes.exists():
        for line in episodes.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done[(r["method"], r["task"], r["seed"], r["trial"])] = r
    th = TaskThresholds()
    ctx = context_for(Settings(broker_url=None, artifacts_dir=out / "artifacts"))
    rss0, rss10, ran = rss_mb(), None, 0  # memory: at the start, once models and caches are warm, at the end
    freed = 0  # artifact files removed after pipeline episodes
    t0 = time.perf_counter()
    records = []
    for method in cfg.methods:
        for task in cfg.tasks:
            for entry in entries[task]:
                for trial in range(cfg.trials):
                    key = (method, task, entry["seed"], trial)
                    if key in done:
                        records.append(done[key])
                        continue
                    scene = scene_of(task, entry["seed"])
                    t = time.perf_counter()
                    picture = trial == 0 and entry is entries[task][0]  # one picture per method and task
                    if method in DIRECT_METHODS:
                        rec = direct_episode(
                            method,
                            scene,
                            entry["tools_ok"][0],
                            cfg.mode,
                            trial,
                            cfg.plan_timeout,
                            th,
                            picture,
                        )
                    else:
                        rec = _pipeline_episode(ctx, scene, entry, cfg, trial, PIPELINE_METHODS[method])
                        if not cfg.keep_artifacts:  # the record is what the benchmark keeps
                            freed += ctx.artifacts.sweep(max_age=-1.0, max_bytes=0)["removed"]
                    if rec.get("key_frames"):
                        from services.simulator.physics.pictures import episode_pictures

                        stem = out / "pictures" / f"{method}-{task}-{entry['seed']}"
                        png, gif = episode_pictures(scene, rec["key_frames"], stem)
                        rec["pictures"] = [str(png.relative_to(out)), str(gif.relative_to(out))]
                    rec = {k: v for k, v in rec.items() if k != "key_frames"} | {
                        "method": method,
                        "task": task,
                        "seed": entry["seed"],
                        "trial": trial,
                        "episode_s": round(time.perf_counter() - t, 3),
                    }
                    with episodes.open("a") as f:
                        f.write(json.dumps(rec) + "\n")
                    trim_heap()  # the episode's scene, worlds and clouds are freed: give the pages back
                    ran += 1
                    if ran == 10:
                        rss10 = rss_mb()
                    records.append(rec)
                    if progress:
                        progress(
                            f"{method} {task} {entry['seed']}/{trial}: {'ok' if rec['success'] else rec.get('failure_stage', 'fail')}"
                        )
    pictures = {f"{r['method']}/{r['task']}": r["pictures"] for r in records if r.get("pictures")}
    summary = summarise(records, cfg) | {
        "pictures": pictures,
        "seconds": round(time.perf_counter() - t0, 1),
        "rss_mb": {"start": rss0, "after_10_episodes": rss10, "end": rss_mb(), "episodes_run": ran},
        "scene_set": str(cfg.scene_set.name),
        "artifacts": "kept in artifacts/"
        if cfg.keep_artifacts
        else f"removed after each episode ({freed} files)",
    }
    write_json(out / "results.json", summary)
    write_text(out / "table.md", table(summary))
    bar_chart(
        out / "chart.png",
        {t: {m: summary["methods"][m][t]["success"] for m in cfg.methods} for t in cfg.tasks},
        list(cfg.methods),
        f"Physics success per task ({cfg.mode} mode)",
    )
    return summary
