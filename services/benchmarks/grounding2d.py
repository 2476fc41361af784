"""A GROW2Bench-style benchmark on the scene kit: which tool, and where on it.

The paper's GROW2Bench (appendix) has 10 task types × 50 generated images, each with a target, one tool and
four distractors, and scores tool selection and the 2D IoU of the tool's affordance region against human
annotation. Here every scene is a scene-kit scene of one task type with a target, exactly one acceptable
tool and four other candidate tools (``candidates=5, acceptable=1, distractors=0``), so the ground truth is
exact: the acceptable tool's function part (task table) in the observation's part labels.

Per scene the whole stage graph runs embedded (no plan) with whatever backends this process is configured
for (``REASONER_*``, ``SEGMENTER_*``, ``RECONSTRUCTOR_*``; ``options.reconstructor``), and it is scored:

- **selection**: the chosen tool is the acceptable one;
- **IoU**: the fused ``tool_function`` region projected into the image (visible points only, closed by one
  pixel; ``evaluation.adapters.region_mask``) against the true function-part mask — 0 when the wrong tool
  was chosen or the job failed;
- **AGD20K-style** KLD / SIM / NSS of the region's heat map (``region_heatmap``) against that mask (× 255
  as an 8-bit map, the AGD20K protocol at 224 × 224);
- **PIAD-style** aIoU / AUC (× 100) / SIM / MAE of per-point scores (``point_scores``) on 2048 points sampled on the
  acceptable tool's true mesh (world frame) against their function-part labels.

Results: ``DIR/episodes.jsonl`` (one record per scene, appended as it finishes; a rerun skips scenes already
there), ``DIR/results.json``, ``DIR/table.md`` and ``DIR/chart.png``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from services.common.geometry import sample_surface
from services.common.settings import Settings
from services.common.vocab import SCENE_TASKS
from services.evaluation.adapters import point_scores, region_heatmap, region_mask
from services.evaluation.metrics import agd20k_scores, piad_sample
from services.evaluation.report import bar_chart, table, write_json, write_text
from services.pipeline.runner import context_for, run_embedded
from services.simulator.scene import Scene, SceneError
from services.simulator.stages import cached_scene

SCENE_ARGS = {"candidates": 5, "acceptable": 1, "distractors": 0}
N_POINTS = 2048
METRICS = ("selection", "IoU", "KLD", "SIM", "NSS", "aIoU", "AUC", "SIM3D", "MAE")


@dataclass
class BenchSettings:
    """What the benchmark runs: task types, scenes per task (seeds from ``first_seed`` on, skipping seeds
    the scene kit cannot place), occlusion, the job's options (e.g. ``reconstructor``, ``n_views``)."""

    tasks: tuple[str, ...] = SCENE_TASKS
    scenes: int = 20
    first_seed: int = 0
    occlusion: float = 0.0
    options: dict = field(default_factory=dict)
    max_seed_tries: int = 10

    def __post_init__(self) -> None:
        bad = [t for t in self.tasks if t not in SCENE_TASKS]
        if bad:
            raise ValueError(f"unknown task type(s) {bad}; one of {', '.join(SCENE_TASKS)}")
        if not 1 <= self.scenes <= 500:
            raise ValueError(f"scenes must be in [1, 500], got {self.scenes}")


def _scene(task: str, seed: int, occlusion: float) -> Scene:
    # The observe stage samples the same scene through this cache, so it is sampled once per scene.
    return cached_scene(
        task, seed, occlusion, SCENE_ARGS["candidates"], SCENE_ARGS["acceptable"], SCENE_ARGS["distractors"]
    )


def ground_truth(scene: Scene, obs=None) -> dict:
    """The acceptable tool, its function part, the part's image mask (H, W) and labelled mesh points."""
    (tool,) = scene.acceptable_tools()
    obj = next(o for o in scene.objects if o.instance_id == tool["object_id"])
    k = obj.mesh.part_names.index(tool["function_part"])
    part_img = (obs or scene.render()).part[0]
    pts, fi = sample_surface(obj.world_vertices(), obj.mesh.faces, N_POINTS, seed=scene.seed)
    return {
        "tool": tool["category"],
        "part": tool["function_part"],
        "mask": part_img == obj.part_ids[k],
        "points": pts,
        "labels": (obj.mesh.face_part[fi] == k).astype(np.float64),
    }


def score_scene(ctx, scene: Scene, job: dict) -> dict:
    """One scene's record: selection, IoU and the AGD20K- and PIAD-style metrics (see the module docstring)."""
    obs = scene.render()
    gt = ground_truth(scene, obs)
    rec = {"task": scene.task, "seed": scene.seed, "tool_truth": gt["tool"], "part_truth": gt["part"]}
    zero = {"selection": 0.0, "IoU": 0.0}
    if job["status"] != "succeeded":
        return rec | zero | {"error": job.get("error") or job["status"]}
    res = job["result"]
    sel = res["selection"]
    rec |= {"tool": sel["tool"], "part": sel["function_part"], "selection": float(sel["tool"] == gt["tool"])}
    region = res["regions"].get("tool_function")
    if region is None:
        return rec | {"IoU": 0.0, "error": "no tool_function region"}
    arrays = ctx.artifacts.get_arrays(region["artifacts"]["data"])
    depth = obs.depth[0]
    truth = gt["mask"]
    if sel["tool"] == gt["tool"]:
        pred = region_mask(arrays["points"], scene.intrinsics, depth)
        union = np.count_nonzero(pred | truth)
        rec["IoU"] = float(np.count_nonzero(pred & truth) / union) if union else 0.0
    else:
        rec["IoU"] = 0.0  # the region is on another object
    heat = region_heatmap(arrays["points"], scene.intrinsics, depth)
    rec |= agd20k_scores(heat, truth.astype(np.float64) * 255.0)
    world = arrays.get("points_world")
    if world is not None and gt["labels"].any() and not gt["labels"].all():
        s3 = piad_sample(point_scores(gt["points"], world), gt["labels"])
        rec |= {"aIoU": s3["aIoU"] * 100, "AUC": s3["AUC"] * 100, "SIM3D": s3["SIM"], "MAE": s3["MAE"]}
    return rec


def _mean(records: list[dict], m: str) -> float:
    vals = [r[m] for r in records if isinstance(r.get(m), int | float) and np.isfinite(r[m])]
    return float(np.mean(vals)) if vals else float("nan")


def summarise(records: list[dict], tasks: tuple[str, ...]) -> dict:
    """Per task type and overall means (selection and IoU count failed jobs as 0)."""
    per = {}
    for t in tasks:
        rs = [r for r in records if r["task"] == t]
        if rs:
            per[t] = {m: _mean(rs, m) for m in METRICS} | {"n": len(rs)}
    overall = {m: _mean(records, m) for m in METRICS} | {"n": len(records)}
    return {"tasks": per, "overall": overall}


def run(
    out: Path,
    cfg: BenchSettings,
    settings: Settings | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Run the benchmark into ``out`` (resumable) and return the summary written to ``results.json``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    episodes = out / "episodes.jsonl"
    done = {}
    if episodes.exists():
        for line in episodes.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done[(r["task"], r["seed"])] = r
    ctx = context_for(settings or Settings(broker_url=None, artifacts_dir=out / "artifacts"))
    records: list[dict] = []
    t0 = time.perf_counter()
    for task in cfg.tasks:
        seed, got, tries = cfg.first_seed, 0, 0
        while got < cfg.scenes:
            if (task, seed) in done:
                records.append(done[(task, seed)])
                got, seed = got + 1, seed + 1
                continue
            try:
                scene = _scene(task, seed, cfg.occlusion)
            except SceneError as exc:  # this seed cannot hold 5 candidates: take the next one
                tries += 1
                if tries > cfg.max_seed_tries * cfg.scenes:
                    raise RuntimeError(f"{task}: too many seeds the scene kit cannot place ({exc})") from exc
                seed += 1
                continue
            body = {
                "scene": {"task": task, "seed": seed, "occlusion": cfg.occlusion, **SCENE_ARGS},
                "options": {"plan": False, **cfg.options},
            }
            t = time.perf_counter()
            job = run_embedded(ctx, _record(body), job_id=f"bench-{task}-{seed}")
            rec = score_scene(ctx, scene, job) | {"seconds": round(time.perf_counter() - t, 3)}
            with episodes.open("a") as f:
                f.write(json.dumps(rec) + "\n")
            records.append(rec)
            if progress:
                progress(f"{task} seed {seed}: tool {rec.get('tool', '-')} IoU {rec['IoU']:.2f}")
            got, seed = got + 1, seed + 1
    summary = summarise(records, cfg.tasks) | {
        "scene": SCENE_ARGS | {"occlusion": cfg.occlusion},
        "options": cfg.options,
        "backends": _backends(),
        "seconds": round(time.perf_counter() - t0, 1),
    }
    write_json(out / "results.json", summary)
    write_text(out / "table.md", report(summary))
    bar_chart(
        out / "chart.png",
        {t: {"selection": v["selection"], "IoU": v["IoU"]} for t, v in summary["tasks"].items()},
        ["selection", "IoU"],
        "Scene-kit GROW2Bench: tool selection accuracy and tool-region IoU",
    )
    return summary


def _record(body: dict) -> dict:
    from services.common.schemas import GroundRequest

    return GroundRequest.model_validate(body).record()


def _backends() -> dict:
    """The backends this process is configured for (what the stages will build)."""
    from services.reasoner.config import ReasonerSettings
    from services.reconstructor.config import ReconstructorSettings
    from services.segmenter.config import SegmenterSettings

    return {
        "reasoner": ReasonerSettings().label,
        "segmenter": SegmenterSettings().label,
        "reconstructor": ReconstructorSettings().backend,
    }


def report(summary: dict) -> str:
    """The markdown tables: selection and IoU, then the AGD20K- and PIAD-style metrics, per task type."""
    rows = dict(summary["tasks"]) | {"all": summary["overall"]}
    b = summary["backends"]
    head = (
        f"Scene kit, {summary['overall']['n']} scenes (a target, 1 acceptable tool, 4 other candidates); "
        f"reasoner {b['reasoner']}, segmenter {b['segmenter']}, reconstructor "
        f"{summary['options'].get('reconstructor') or b['reconstructor']}.\n\n"
    )
    return (
        head
        + table(rows, ["selection", "IoU"], "task")
        + "\nAGD20K-style (region heat map vs the true part mask):\n\n"
        + table(rows, ["KLD", "SIM", "NSS"], "task")
        + "\nPIAD-style (per-point scores on the true tool mesh):\n\n"
        + table(rows, ["aIoU", "AUC", "SIM3D", "MAE"], "task")
    )
