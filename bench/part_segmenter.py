"""Part segmenter benchmark: the CPU geometric part segmenter against the scene kit's true part labels.

For every tool category of the five planned tasks (the acceptable tools of pound, cut, lift, sweep, pour),
``--seeds`` objects are built, turned by a random rotation (the segmenter gets only the mesh, the up
direction and the reasoner's part names for the category, never the object frame or the labels) and
segmented. Score: face-area IoU per true part name, averaged per category, then over categories. Target:
mean IoU >= 0.7.

    python bench/part_segmenter.py [--seeds 10] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.spatial.transform import Rotation

from services.common.vocab import PLANNED_TASKS
from services.reasoner.knowledge import list_parts
from services.segmenter.geometric import segment_parts
from services.simulator.objects import build_object
from services.simulator.task_table import TASKS


def face_iou(pred: np.ndarray, true: np.ndarray, area: np.ndarray) -> float:
    """Face-area IoU of two (F,) bool face sets (1.0 when both are empty)."""
    union = area[pred | true].sum()
    return 1.0 if union == 0 else float(area[pred & true].sum() / union)


def score_object(category: str, seed: int) -> dict[str, float]:
    """IoU per true part of one randomly turned object of ``category``."""
    m = build_object(category, seed)
    rot = Rotation.random(random_state=seed).as_matrix()
    v = m.vertices @ rot.T + np.random.default_rng(seed).normal(0, 0.3, 3)
    up = rot[:, 2]
    seg = segment_parts(v, m.faces, list_parts(category), up=up, seed=seed)
    area = m.face_areas()
    out = {}
    for i, part in enumerate(m.part_names):
        true = m.face_part == i
        pred = (
            np.ones(len(m.faces), bool)
            if seg.layout == "whole" and len(m.part_names) == 1
            else (seg.labels == seg.parts.index(part) if part in seg.parts else np.zeros(len(m.faces), bool))
        )
        out[part] = face_iou(pred, true, area)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--json", help="write the per-category figures here")
    args = ap.parse_args()
    tools = sorted({t for task in PLANNED_TASKS for t in TASKS[task].tools})
    t0 = time.perf_counter()
    rows = {}
    for cat in tools:
        per_part: dict[str, list[float]] = {}
        for s in range(args.seeds):
            for part, iou in score_object(cat, 1000 + s).items():
                per_part.setdefault(part, []).append(iou)
        rows[cat] = {p: float(np.mean(v)) for p, v in per_part.items()}
    elapsed = time.perf_counter() - t0
    print(f"{'category':14s} {'mean':>5s}  per part (face-area IoU, {args.seeds} objects each)")
    means = []
    for cat, parts in rows.items():
        mean = float(np.mean(list(parts.values())))
        means.append(mean)
        print(f"{cat:14s} {mean:5.2f}  " + ", ".join(f"{p} {v:.2f}" for p, v in parts.items()))
    overall = float(np.mean(means))
    print(
        f"mean IoU over {len(rows)} tool categories: {overall:.3f} (target >= 0.7); "
        f"{elapsed / (len(rows) * args.seeds) * 1000:.0f} ms per object"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"mean_iou": overall, "categories": rows, "seeds": args.seeds}, fh, indent=1)


if __name__ == "__main__":
    main()
