"""Planning benchmark: key poses + grasps + Panda trajectory on scene-kit scenes, per task type.

Regions are the ground-truth part faces of the scene's first acceptable tool (grasp, function part) and of
the target (function part), in the world frame; the other objects are obstacles. Reports the median and
p90 wall time of key poses + grasps + motion and the success rate per task type, and re-checks every
returned trajectory with the independent FK/FCL checker. Target: median <= 1 s on 2 cores for the plans
found on the first motion-planned (grasp, key-pose variant) pair (pairs the IK screen rejects before it
cost milliseconds, and their time is counted); every scene's median and p90 are printed beside it.

    python bench/planning.py [--quick] [--scenes 50]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
import trimesh

from services.common.errors import InvalidInputError
from services.common.vocab import PLANNED_TASKS
from services.planner.check import check_trajectory, panda_model
from services.planner.config import GraspSettings, MotionSettings
from services.planner.grasps import AntipodalSampler, Grasp
from services.planner.skills import RegionGeometry
from services.planner.tool_use import plan_tool_use
from services.simulator.scene import sample_scene
from services.simulator.task_table import get_task


def _world_mesh(o) -> trimesh.Trimesh:
    v = o.mesh.vertices @ o.T_world_object[:3, :3].T + o.T_world_object[:3, 3]
    return trimesh.Trimesh(v, o.mesh.faces, process=False)


def _region(o, part: str, n: int = 3000) -> RegionGeometry:
    faces = o.mesh.faces[o.mesh.face_part == o.mesh.part_names.index(part)]
    return RegionGeometry.from_faces(o.world_vertices(), faces, n)


def table_bound(tool: trimesh.Trimesh, G: RegionGeometry, table_z: float = 0.0) -> str | None:
    """Why no grasp of ``G`` clears the table, when that is the reason: the same sampler (every pair it
    finds, not only the best 20) with the table and the other objects left out, each grasp held as near
    the fingertips as the sampler allows; how far under the table z (m) the highest-reaching of them
    still puts the hand or a finger. None when one of them clears the table (the failure lies elsewhere)."""
    cfg = GraspSettings(n_points=1000, max_candidates=5000)
    sampler = AntipodalSampler(cfg)
    try:
        free = sampler.sample(tool, G.points, G.normals, [], table_height=None)
    except InvalidInputError as exc:
        return f"no antipodal pair fits the opening ({exc})"
    if not free:
        return "no grasp clears the tool itself"

    def lowest(g: Grasp) -> float:
        T = g.T_world_ee.copy()
        T[:3, 3] -= (max(cfg.contact_depths) - g.details["depth"]) * T[:3, 2]  # held by the tips
        return sampler.gripper.lowest(T, g.opening)

    best = max(lowest(g) for g in free)
    if best >= table_z:
        return None
    return f"each of the {len(free)} grasps that fit the opening reaches under the table, the best by {100 * (table_z - best):.1f} cm"


def main() -> None:
    ap = argparse.ArgumentParser(description="GROW² planning benchmark")
    ap.add_argument("--quick", action="store_true", help="10 scenes, well under 45 s")
    ap.add_argument("--scenes", type=int, default=None)
    ap.add_argument("--timeout", type=float, default=None, help="planning timeout per scene, s (10; quick 4)")
    args = ap.parse_args()
    n = args.scenes or (10 if args.quick else 50)
    args.timeout = args.timeout or (4.0 if args.quick else 10.0)
    model = panda_model()
    times, by_task, checked, reasons, first_try = [], defaultdict(list), [], defaultdict(int), []
    under = {}  # scene → why no grasp of its tool clears the table
    t_all = time.perf_counter()
    for i in range(n):
        task = PLANNED_TASKS[i % len(PLANNED_TASKS)]
        s = sample_scene(task, 2000 + i)
        acc = s.acceptable_tools()[0]
        tool_o, tgt = s.objects[acc["object_id"] - 1], s.target
        tool, target = _world_mesh(tool_o), _world_mesh(tgt)
        others = [
            _world_mesh(o) for o in s.objects if o.instance_id not in (tool_o.instance_id, tgt.instance_id)
        ]
        G = _region(tool_o, acc["grasp_part"])
        A = _region(tool_o, acc["function_part"])
        B = _region(tgt, get_task(task).targets[tgt.category])
        t = time.perf_counter()
        try:
            out = plan_tool_use(
                task, tool, target, G, A, B, others, motion=MotionSettings(timeout=args.timeout)
            )
            ok, why = out.success, out.failure
        except InvalidInputError as exc:
            out, ok, why = None, False, str(exc)
        dt = time.perf_counter() - t
        if not ok and "no collision-free grasp" in (why or "") and (bound := table_bound(tool, G)):
            under[i] = f"{task} {i} ({tool_o.category}): {bound}"
        times.append(dt)
        by_task[task].append(ok)
        if not ok:
            reasons[(why or "")[:70]] += 1
        if (
            ok and not out.motion.failures
        ):  # the first motion-planned pair succeeded (screened pairs are cheap)
            first_try.append(dt)
        if ok:
            traj = out.motion.trajectory
            rep = check_trajectory(
                model,
                traj,
                {"target": target, **{f"o{k}": m for k, m in enumerate(others)}},
                tool=tool,
                T_hand_tool=np.linalg.inv(out.grasp.T_world_ee),
                allow_tool_with=("target",),
                interaction_from=traj.segments[4][1],
                finger=out.motion.finger_opening,
            )
            checked.append(rep.collision_free)
            if not rep.collision_free:
                print(f"    independent check: collision {rep.first_collision}")
        print(
            f"{i:3d} {task:6s} {tool_o.category:12s} -> {tgt.category:8s} {'ok  ' if ok else 'FAIL'} {dt:6.2f} s"
            + ("" if ok else f"  {why[:80] if why else ''}")
        )
    t = np.array(times)
    print(f"\n== Planning on {n} scenes (key poses + grasps + motion), 2 cores ==")
    print(f"every scene: median {np.median(t):.2f} s, p90 {np.percentile(t, 90):.2f} s")
    if first_try:
        f = np.array(first_try)
        print(
            f"plans whose first motion-planned (grasp, variant) pair succeeded ({len(f)}): median {np.median(f):.2f} s, p90 "
            f"{np.percentile(f, 90):.2f} s (median <= 1 s: {'PASS' if np.median(f) <= 1.0 else 'FAIL'})"
        )
    for task in PLANNED_TASKS:
        v = by_task.get(task, [])
        if v:
            print(f"  {task:6s} success {np.mean(v):5.0%} ({sum(v)}/{len(v)})")
    print(
        f"overall success {np.mean([x for v in by_task.values() for x in v]):.0%}; independent re-check "
        f"collision-free: {sum(checked)}/{len(checked)}"
    )
    if under:
        print(
            f"no parallel-jaw grasp clears the table in {len(under)} scenes (the sampler without the table):"
        )
        for line in under.values():
            print(f"  {line}")
        total, done = sum(len(v) for v in by_task.values()), sum(sum(v) for v in by_task.values())
        print(f"success on the other {total - len(under)} scenes: {done}/{total - len(under)}")
    if reasons:
        print(
            "failure reasons: "
            + "; ".join(f"{k} ({c})" for k, c in sorted(reasons.items(), key=lambda x: -x[1]))
        )
    print(f"total {time.perf_counter() - t_all:.1f} s")


if __name__ == "__main__":
    main()
