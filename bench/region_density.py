"""Region density benchmark: the same scene-kit jobs with every fused point stored (``region_voxel`` 0, the
baseline) and with the default voxel (2 mm), in the same run. Prints per job the stored region points, the
regions' ``.npz`` bytes, the bytes every artifact of the job takes, whether it planned, and the ratios.

    python bench/region_density.py [--tasks pound cut lift sweep pour] [--seed 2] [--voxel 0.002]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from services.common.schemas import GroundRequest
from services.common.settings import Settings
from services.pipeline.runner import context_for, run_embedded


def _dir_bytes(d: Path) -> int:
    return sum(p.stat().st_size for p in d.rglob("*") if p.is_file())


def run(task: str, seed: int, voxel: float) -> dict:
    """One embedded job (oracle reconstruction, 8 views, planned) in a fresh artifact folder."""
    opts = {"reconstructor": "oracle", "region_voxel": voxel}
    rec = GroundRequest(scene={"task": task, "seed": seed}, options=opts).record()
    with tempfile.TemporaryDirectory() as d:
        ctx = context_for(Settings(broker_url=None, artifacts_dir=Path(d)))
        t0 = time.perf_counter()
        job = run_embedded(ctx, rec)
        wall = time.perf_counter() - t0
        if job["status"] != "succeeded":
            return {"status": job["status"], "error": job["error"], "wall_s": wall}
        res = job["result"]
        npz = sum(ctx.artifacts.path(r["artifacts"]["data"]).stat().st_size for r in res["regions"].values())
        return {
            "status": "succeeded",
            "points": sum(r["points"] for r in res["regions"].values()),
            "npz_bytes": npz,
            "job_bytes": _dir_bytes(Path(d)),
            "planned": bool(res["plan"] and res["plan"]["success"]),
            "wall_s": wall,
        }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=["pound", "cut", "lift", "sweep", "pour"])
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--voxel", type=float, default=0.002)
    a = ap.parse_args()
    print(f"{'task':6} {'voxel':>6} {'points':>8} {'npz MB':>8} {'job MB':>8} {'plan':>5} {'wall s':>7}")
    tot = {0.0: [0, 0, 0], a.voxel: [0, 0, 0]}
    for task in a.tasks:
        for v in (0.0, a.voxel):
            r = run(task, a.seed, v)
            if r["status"] != "succeeded":
                print(f"{task:6} {v:6.3f} {r['status']}: {r['error']}")
                continue
            t = tot[v]
            t[0], t[1], t[2] = t[0] + r["points"], t[1] + r["npz_bytes"], t[2] + r["job_bytes"]
            print(
                f"{task:6} {v:6.3f} {r['points']:8d} {r['npz_bytes'] / 1e6:8.2f} {r['job_bytes'] / 1e6:8.2f} "
                f"{'ok' if r['planned'] else 'no':>5} {r['wall_s']:7.1f}"
            )
    (p0, n0, j0), (p1, n1, j1) = tot[0.0], tot[a.voxel]
    if p0 and p1:
        print(
            f"ratio voxel {a.voxel} / every point: points {p1 / p0:.3f}, region npz {n1 / n0:.3f}, "
            f"job artifacts {j1 / j0:.3f}"
        )


if __name__ == "__main__":
    main()
