"""Closed-loop benchmark: does a job end with a valid plan for an acceptable tool — open loop (one tool
choice, final) vs closed loop (the choice checked for grasp, reach and function-part geometry, planned, and
re-selected with the reason, at most ``--attempts`` times)?

Scene-kit scenes of the five planned tasks (seeds 3000 + i, task i mod 5) run as embedded jobs: the default
knowledge reasoner, the oracle segmenter and the ``--reconstructor`` (oracle by default: the loop, not the
reconstruction, is measured here). A job counts when its plan succeeded (the planner's own collision and
reach checks and the independent re-check) and its final tool is one of the scene's acceptable tools (the
answer key, never shown to the pipeline). Prints both shares, the attempts per job, the extra time the loop
costs and what it does not recover, and why.

    python bench/closed_loop.py [--quick] [--scenes 100] [--attempts 3]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

from services.common.schemas import GroundRequest
from services.common.settings import Settings
from services.common.vocab import PLANNED_TASKS
from services.pipeline.runner import context_for, run_embedded


def run_job(root: Path, task: str, seed: int, attempts: int, reconstructor: str, timeout: float) -> dict:
    """One embedded job in its own artifact folder, removed afterwards (a job leaves ~100 MB)."""
    folder = Path(tempfile.mkdtemp(prefix="job-", dir=root))
    try:
        ctx = context_for(Settings(broker_url=None, artifacts_dir=folder))
        return _run_job(ctx, task, seed, attempts, reconstructor, timeout)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _run_job(ctx, task: str, seed: int, attempts: int, reconstructor: str, timeout: float) -> dict:
    req = GroundRequest(
        scene={"task": task, "seed": seed},
        options={
            "reconstructor": reconstructor,
            "attempts": attempts,
            "plan_timeout": timeout,
            "points_per_region": 0,
            "masks": False,
        },
    )
    t = time.perf_counter()
    job = run_embedded(ctx, req.record(), job_id=f"{task}-{seed}-{attempts}")
    dt = time.perf_counter() - t
    if job["status"] != "succeeded":
        return {
            "ok": False,
            "time": dt,
            "attempts": 0,
            "why": f"job failed: {job['error']}"[:160],
            "tools": [],
        }
    r = job["result"]
    sel, plan = r["selection"], r["plan"] or {}
    acceptable = set(r["answer_key"]["acceptable_tools"])
    tried = sel.get("attempts", [])
    ok = bool(plan.get("success")) and sel["tool"] in acceptable
    why = None
    if not ok:
        if not plan.get("success"):
            last = tried[-1] if tried else {}
            why = f"{last.get('code') or 'no plan'}: {str(last.get('reason') or plan.get('failure'))[:110]}"
        else:
            why = f"planned with a tool outside the answer key ({sel['tool']})"
    return {
        "ok": ok,
        "time": dt,
        "attempts": len(tried),
        "why": why,
        "tools": [f"{a['tool']}:{a.get('code') or a['outcome']}" for a in tried],
        "acceptable": sorted(acceptable),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description="GROW² closed-loop benchmark")
    ap.add_argument("--quick", action="store_true", help="10 scenes")
    ap.add_argument("--scenes", type=int, default=None, help="scenes (default 100)")
    ap.add_argument("--attempts", type=int, default=3)
    ap.add_argument("--reconstructor", default="oracle", choices=["oracle", "classical"])
    ap.add_argument("--timeout", type=float, default=10.0, help="planning budget per attempt, s")
    args = ap.parse_args()
    n = args.scenes or (10 if args.quick else 100)
    tmp = Path(tempfile.mkdtemp(prefix="grow2-closed-loop-"))
    rows = []
    t_all = time.perf_counter()
    for i in range(n):
        task, seed = PLANNED_TASKS[i % len(PLANNED_TASKS)], 3000 + i
        o = run_job(tmp, task, seed, 1, args.reconstructor, args.timeout)
        c = run_job(tmp, task, seed, args.attempts, args.reconstructor, args.timeout)
        rows.append({"task": task, "seed": seed, "open": o, "closed": c})
        print(
            f"{i:3d} {task:6s} open {'ok  ' if o['ok'] else 'FAIL'} {o['time']:5.1f} s | closed "
            f"{'ok  ' if c['ok'] else 'FAIL'} {c['time']:5.1f} s  {c['attempts']} att  {' > '.join(c['tools'])}"
            + ("" if c["ok"] else f"  [{c['why']}]"),
            flush=True,
        )
    print(f"\n== Closed loop on {n} scene-kit scenes ({args.reconstructor} reconstructor), embedded ==")
    for task in PLANNED_TASKS:
        r = [x for x in rows if x["task"] == task]
        if r:
            print(
                f"  {task:6s} open {np.mean([x['open']['ok'] for x in r]):5.0%}  closed "
                f"{np.mean([x['closed']['ok'] for x in r]):5.0%}  ({len(r)} scenes)"
            )
    op = np.mean([x["open"]["ok"] for x in rows])
    cl = np.mean([x["closed"]["ok"] for x in rows])
    print(f"valid plan for an acceptable tool: open loop {op:.1%}, closed loop {cl:.1%}")
    att = Counter(x["closed"]["attempts"] for x in rows)
    print("attempts per closed-loop job: " + ", ".join(f"{k}: {v}" for k, v in sorted(att.items())))
    to, tc = np.array([x["open"]["time"] for x in rows]), np.array([x["closed"]["time"] for x in rows])
    print(
        f"time per job: open median {np.median(to):.1f} s, closed median {np.median(tc):.1f} s; the loop "
        f"adds {np.sum(tc - to) / max(1, sum(x['closed']['attempts'] > 1 for x in rows)):.1f} s per re-selected job "
        f"(mean), closed/open total {tc.sum() / to.sum():.2f}x"
    )
    failed_open = [x for x in rows if not x["open"]["ok"]]
    rec = sum(x["closed"]["ok"] for x in failed_open)
    print(f"open-loop failures recovered by the loop: {rec}/{len(failed_open)}")
    left = Counter((x["closed"]["why"] or "").split(":")[0] for x in rows if not x["closed"]["ok"])
    if left:
        print("not recovered: " + "; ".join(f"{k} ({v})" for k, v in left.most_common()))
        for x in rows:
            if not x["closed"]["ok"]:
                print(f"    {x['task']} seed {x['seed']}: {x['closed']['why']}")
    lost = [x for x in rows if x["open"]["ok"] and not x["closed"]["ok"]]
    print(f"open-loop successes lost by the loop: {len(lost)}")
    print(f"total {time.perf_counter() - t_all:.0f} s")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
