"""The physics benchmark's summary: success per method and task (mean ± std over trials), failures by stage,
time per episode, and the markdown table shaped like the paper's Table 3."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from services.common.vocab import PLANNED_TASKS
from services.simulator.physics.tasks import TaskThresholds

if TYPE_CHECKING:
    from services.benchmarks.sim import SimBenchSettings


def rss_mb() -> float:
    """This process's resident set size in MB (NaN where /proc is missing)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return float("nan")


def summarise(records: list[dict], cfg: SimBenchSettings) -> dict:
    """Per method and task: mean success over trials (each trial's rate over scenes) ± std; the average
    over tasks; failures by stage; time per episode split into pipeline / planning / physics."""
    methods: dict = {}
    failures: dict = {}
    times: dict = {}
    for m in cfg.methods:
        per = {}
        for t in cfg.tasks:
            rs = [r for r in records if r["method"] == m and r["task"] == t]
            rates = [np.mean([r["success"] for r in rs if r["trial"] == k]) for k in range(cfg.trials)]
            rates = [x for x in rates if np.isfinite(x)]
            per[t] = {
                "success": float(np.mean(rates)) if rates else float("nan"),
                "std": float(np.std(rates)) if rates else float("nan"),
                "n": len(rs),
            }
        per["average"] = float(np.mean([per[t]["success"] for t in cfg.tasks]))
        methods[m] = per
        rs = [r for r in records if r["method"] == m]
        f = defaultdict(int)
        for r in rs:
            if not r["success"]:
                f[r.get("failure_stage", "task criterion unmet")] += 1
        failures[m] = dict(f)
        times[m] = {
            "episode_s": float(np.mean([r["episode_s"] for r in rs])) if rs else float("nan"),
            "physics_s": float(np.mean([r.get("seconds", 0.0) for r in rs])) if rs else float("nan"),
            "planning_s": float(
                np.mean([r.get("planning_s", (r.get("timings") or {}).get("plan", 0.0)) for r in rs])
            )
            if rs
            else float("nan"),
        }
    return {
        "methods": methods,
        "failures": failures,
        "times": times,
        "mode": cfg.mode,
        "trials": cfg.trials,
        "scenes_per_task": cfg.scenes,
        "thresholds": TaskThresholds().to_dict(),
    }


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
        cells = [f"{100 * per[t]['success']:.1f} ± {100 * per[t]['std']:.1f}" for t in tasks]
        lines.append(f"| {m} | " + " | ".join(cells) + f" | {100 * per['average']:.1f} |")
    lines.append(
        "\nFailures by stage: " + "; ".join(f"{m}: {dict(f)}" for m, f in summary["failures"].items())
    )
    if summary.get("pictures"):
        links = ", ".join(f"[{k}]({v[0]}) ([gif]({v[1]}))" for k, v in summary["pictures"].items())
        lines.append("\nEpisode pictures (key frames): " + links)
    return "\n".join(lines) + "\n"
