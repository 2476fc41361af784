"""Warm embedded job benchmark: whole jobs with planning on scene-kit scenes, in one process whose caches
and models are already loaded (a first job warms them and is not counted), as ``grow2 serve`` in embedded
mode runs them. Prints per job the wall time and its three slowest stages, then the median and p90 against
the target (≤ 5 s median on 2 cores), and the median time per stage.

    python bench/warm_job.py [--jobs 10] [--tasks pound cut lift sweep pour] [--reconstructor classical]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from services.common.schemas import GroundRequest
from services.common.settings import Settings
from services.pipeline.runner import context_for, run_embedded

TARGET_S = 5.0


def job(ctx, task: str, seed: int, reconstructor: str) -> tuple[float, dict, str]:
    """(wall s, stage timings, plan verdict) of one embedded job with planning."""
    rec = GroundRequest(scene={"task": task, "seed": seed}, options={"reconstructor": reconstructor}).record()
    t0 = time.perf_counter()
    j = run_embedded(ctx, rec)
    wall = time.perf_counter() - t0
    if j["status"] != "succeeded":
        return wall, {}, f"job {j['status']}: {j['error']}"
    plan = j["result"].get("plan") or {}
    return wall, j["result"]["timings"], "ok" if plan.get("success") else f"failed ({plan.get('failure')})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=10)
    ap.add_argument("--tasks", nargs="+", default=["pound", "cut", "lift", "sweep", "pour"])
    ap.add_argument("--reconstructor", default="classical", choices=["classical", "oracle"])
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        ctx = context_for(Settings(broker_url=None, artifacts_dir=Path(d)))
        w, _, _ = job(ctx, a.tasks[0], 0, a.reconstructor)
        print(f"warm-up job: {w:.1f} s (not counted)")
        walls, per_stage = [], defaultdict(list)
        for k in range(a.jobs):
            task, seed = a.tasks[k % len(a.tasks)], 1 + k // len(a.tasks)
            wall, timings, verdict = job(ctx, task, seed, a.reconstructor)
            walls.append(wall)
            for s, t in timings.items():
                per_stage[s].append(t)
            top = ", ".join(f"{s} {t:.1f}" for s, t in sorted(timings.items(), key=lambda x: -x[1])[:3])
            print(f"{task:6} seed {seed}: {wall:5.1f} s  plan {verdict[:60]:60}  slowest: {top}")
    med = statistics.median(walls)
    p90 = sorted(walls)[max(0, round(0.9 * len(walls)) - 1)]
    print(
        f"\nwarm job, {a.reconstructor} reconstructor, {len(walls)} jobs: median {med:.2f} s, p90 {p90:.2f} s"
    )
    print(
        f"target median <= {TARGET_S:.0f} s: {'MET' if med <= TARGET_S else 'NOT MET'} (ratio {med / TARGET_S:.2f})"
    )
    print(
        "median per stage (s): " + ", ".join(f"{s} {statistics.median(v):.2f}" for s, v in per_stage.items())
    )


if __name__ == "__main__":
    main()
