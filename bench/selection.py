"""Tool and part selection benchmark for the offline knowledge reasoner on scene-kit scenes.

Each scene gives the reasoner the object names (as a segmenter would), parts from the reasoner's own
lexicon, and each object's observed points and normals from the RGB-D observation; the answer key is the
scene kit's task table (never shown to the reasoner). Reports, per task type and overall: acceptable tool
chosen, and all three parts right (grasp, function, target) — also on the held-out split: scenes whose
acceptable tools are all outside the reasoner's part lexicon, and scenes with a held-out paraphrase.

    python bench/selection.py [--quick] [--scenes 220]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from services.common.geometry import point_map, point_normals
from services.reasoner.knowledge import PART_LEXICON, Candidate, list_parts, select
from services.simulator.scene import sample_scene
from services.simulator.task_table import TASKS, get_task


def evaluate(n: int) -> list[dict]:
    rows = []
    tasks = list(TASKS)
    for i in range(n):
        task = tasks[i % len(tasks)]
        s = sample_scene(task, 7000 + i)
        obs = s.render()
        pm = point_map(obs.depth[0], s.intrinsics)
        nm = point_normals(pm)
        cands = []
        for o in s.objects:
            m = obs.instance[0] == o.instance_id
            cands.append(Candidate(o.category, list_parts(o.category), pm[m], nm[m]))
        sel = select(s.instruction, cands)
        spec = get_task(task)
        key = {a["category"]: a for a in s.acceptable_tools()}
        ok_tool = sel.target == s.target.category and sel.tool in key
        ok_parts = False
        if ok_tool:
            a = key[sel.tool]
            ok_parts = (
                sel.grasp_part == a["grasp_part"]
                and sel.function_part == a["function_part"]
                and sel.target_part == spec.targets[s.target.category]
            )
        held_cat = all(c not in PART_LEXICON for c in key)
        rows.append(
            {
                "task": task,
                "tool": ok_tool,
                "parts": ok_parts,
                "held_category": held_cat,
                "held_paraphrase": s.held_out_paraphrase,
                "choice": f"{sel.tool}:{sel.grasp_part}/{sel.function_part}",
                "acceptable": sorted(key),
                "instruction": s.instruction,
            }
        )
    return rows


def _line(name: str, rows: list[dict]) -> str:
    if not rows:
        return f"{name:22s}   n/a"
    return (
        f"{name:22s} tool {np.mean([r['tool'] for r in rows]):5.0%}   parts "
        f"{np.mean([r['parts'] for r in rows]):5.0%}   n={len(rows)}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description="GROW² selection benchmark (knowledge reasoner)")
    ap.add_argument("--quick", action="store_true", help="33 scenes, under 45 s")
    ap.add_argument("--scenes", type=int, default=None)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    n = args.scenes or (33 if args.quick else 220)
    t0 = time.perf_counter()
    rows = evaluate(n)
    by = defaultdict(list)
    for r in rows:
        by[r["task"]].append(r)
        if args.verbose and not r["parts"]:
            print(
                f"  miss {r['task']:6s} '{r['instruction']}': chose {r['choice']}, acceptable {r['acceptable']}"
            )
    print(f"== Knowledge reasoner on {n} scene-kit scenes ==")
    for task in TASKS:
        print(_line(task, by[task]))
    print(_line("all", rows))
    print(_line("held-out categories", [r for r in rows if r["held_category"]]))
    print(_line("held-out paraphrases", [r for r in rows if r["held_paraphrase"]]))
    tool, parts = np.mean([r["tool"] for r in rows]), np.mean([r["parts"] for r in rows])
    print(
        f"targets: acceptable tool {tool:.0%} (>= 85%: {'PASS' if tool >= 0.85 else 'FAIL'}), parts {parts:.0%} "
        f"(>= 80%: {'PASS' if parts >= 0.8 else 'FAIL'})   total {time.perf_counter() - t0:.1f} s"
    )


if __name__ == "__main__":
    main()
