"""Grounding benchmark: region IoU, registration accuracy and per-object speed, each against its reference.

1. IoU (area-weighted, against the ground-truth part faces) of the tool grasp part, tool function part
   and target function part on scene-kit scenes (occlusion levels 0 / 0.3 / 0.5 in turn), side by side:
   multi-view with oracle masks + oracle reconstruction (DBSCAN, and the raw union), the single-view
   ablation (the observation's part mask through the observed depth), and corrupted masks (random
   erosion/dilation, false-positive blobs, one dropped view) with DBSCAN vs the raw union. The
   occlusion rows keep only objects with less than 80 % visible.
2. Registration: oracle meshes perturbed by up to 15° / 5 cm, observed depth with 2 mm noise; success =
   rotation error ≤ 3° (modulo the object's declared symmetry) and centroid translation ≤ 5 mm. Beside
   it, VSD (visible surface discrepancy, τ = 5 mm) < 0.3: how many of the failures are poses the camera
   cannot tell from the true one (a pen spun about its axis, a mug whose handle is hidden).
3. Speed per object (ICP + 8 views + back-projection + DBSCAN) on a ~50k-face mesh at 640×480 against a
   naive version (trimesh rays one view at a time, per-pixel Python gathering, DBSCAN on raw points)
   timed in the same run.

    python bench/grounding.py [--quick] [--scenes 50] [--registrations 200]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np
import trimesh
from sklearn.cluster import DBSCAN

from services.common.camera import Intrinsics, invert, look_at
from services.common.geometry import point_map
from services.common.render import RaycastRenderer, RenderMesh
from services.grounder.config import PROFILES, FusionSettings
from services.grounder.fusion import FusionError, fuse
from services.grounder.metrics import pose_error, region_iou, visible_surface_discrepancy
from services.grounder.registration import register
from services.grounder.single_view import single_view_region
from services.grounder.views import render_views
from services.reconstructor.backends.oracle import OracleReconstructor, random_perturbation
from services.simulator.noise import corrupt_masks
from services.simulator.objects import CATEGORIES, build_object
from services.simulator.scene import sample_scene
from services.simulator.task_table import CORE_TASKS, get_task

ROLES = ("tool grasp", "tool function", "target function")
CONDITIONS = (
    "multi-view DBSCAN",
    "multi-view raw union",
    "multi-view largest only",
    "single view",
    "corrupted DBSCAN",
    "corrupted raw union",
)


def _iou(region, rec, gt):
    if region is None:
        return 0.0
    return region_iou(region.points, rec.vertices, rec.faces, gt, pred_normals=region.normals)


def iou_study(n_scenes: int) -> tuple[dict, dict, int]:
    """Returns IoU lists per (condition, role), per (condition, role) on occluded objects, and #objects."""
    res: dict = defaultdict(list)
    occ: dict = defaultdict(list)
    count = 0
    for i in range(n_scenes):
        task = CORE_TASKS[i % len(CORE_TASKS)]
        s = sample_scene(task, 1000 + i, occlusion=(0.0, 0.3, 0.5)[i % 3])
        obs = s.render()
        pm = point_map(obs.depth[0], s.intrinsics)
        orc = OracleReconstructor.from_scene(s)
        up = invert(s.T_world_camera)[:3, :3] @ np.array([0.0, 0.0, 1.0])
        tool = s.acceptable_tools()[0]
        tgt = s.target
        jobs = [
            (tool["object_id"], tool["grasp_part"], ROLES[0]),
            (tool["object_id"], tool["function_part"], ROLES[1]),
            (tgt.instance_id, get_task(task).targets[tgt.category], ROLES[2]),
        ]
        views = {}
        rng = np.random.default_rng(i)
        for oid, part, role in jobs:
            o = s.objects[oid - 1]
            if oid not in views:
                rec = orc.reconstruct(obs.rgb[0], pm, obs.instance[0] == oid, s.intrinsics)
                views[oid] = (rec, render_views(rec.vertices, rec.faces, up, face_part=rec.face_part))
            rec, mv = views[oid]
            li = rec.part_names.index(part)
            gt = rec.face_part == li
            masks = mv.result.part == li + 1
            row = {
                CONDITIONS[0]: fuse(mv.renderer, mv.result, masks),
                CONDITIONS[1]: fuse(mv.renderer, mv.result, masks, FusionSettings(dbscan=False)),
                CONDITIONS[2]: fuse(mv.renderer, mv.result, masks, FusionSettings(min_cluster_ratio=1.0)),
            }
            sv_mask = obs.part[0] == o.part_ids[li]
            try:
                row[CONDITIONS[3]] = (
                    single_view_region(pm, sv_mask, s.intrinsics, rec.diagonal) if sv_mask.any() else None
                )
            except FusionError:
                row[CONDITIONS[3]] = None
            cm = corrupt_masks(masks, rng, support=mv.result.hit)
            for cond, cfg in (
                (CONDITIONS[4], FusionSettings()),
                (CONDITIONS[5], FusionSettings(dbscan=False)),
            ):
                try:
                    row[cond] = fuse(mv.renderer, mv.result, cm, cfg)
                except FusionError:
                    row[cond] = None
            for cond, region in row.items():
                v = _iou(region, rec, gt)
                res[(cond, role)].append(v)
                if o.visible_fraction < 0.8:
                    occ[(cond, role)].append(v)
            count += 1
    return res, occ, count


def print_table(title: str, res: dict) -> None:
    print(f"\n{title}")
    print(f"{'condition':24s}" + "".join(f"{r:>17s}" for r in ROLES) + f"{'mean':>9s}{'n':>6s}")
    for cond in CONDITIONS:
        vals = [res.get((cond, r), []) for r in ROLES]
        if not any(vals):
            continue
        allv = [x for v in vals for x in v]
        print(
            f"{cond:24s}"
            + "".join(f"{np.mean(v) if v else float('nan'):17.3f}" for v in vals)
            + f"{np.mean(allv):9.3f}{len(allv):6d}"
        )


def registration_study(n: int, profile: str = "robust") -> tuple[list, dict]:
    rows = []
    by_cat: dict = defaultdict(list)
    i = 0
    while len(rows) < n:
        s = sample_scene(CORE_TASKS[i % 5], 5000 + i)
        obs = s.render()
        rng = np.random.default_rng(i)
        d = obs.depth[0].astype(np.float64)
        noisy = np.where(d > 0, d + rng.normal(0.0, 0.002, d.shape), 0.0).astype(np.float32)
        pm = point_map(noisy, s.intrinsics)
        orc = OracleReconstructor.from_scene(s, max_rot_deg=15.0, max_trans=0.05)
        for o in s.objects:
            if len(rows) >= n:
                break
            mask = obs.instance[0] == o.instance_id
            if mask.sum() < 200:
                continue
            rec = orc.reconstruct(obs.rgb[0], pm, mask, s.intrinsics, seed=100 * i + o.instance_id)
            P = np.array(rec.metadata["perturbation"])
            reg = register(rec.vertices, rec.faces, pm[mask], s.intrinsics, PROFILES[profile], seed=i)
            T_co = invert(s.T_world_camera) @ o.T_world_object
            rot, tr = pose_error(reg.T @ P, T_co, o.mesh.vertices, CATEGORIES[o.category].symmetry)
            ok = rot <= 3.0 and tr <= 0.005
            v_est = rec.vertices @ reg.T[:3, :3].T + reg.T[:3, 3]
            v_gt = o.mesh.vertices @ T_co[:3, :3].T + T_co[:3, 3]
            d_est, d_gt = (
                RaycastRenderer([RenderMesh(v, o.mesh.faces, 1)]).render(s.intrinsics, [np.eye(4)]).depth[0]
                for v in (v_est, v_gt)
            )
            vsd = visible_surface_discrepancy(d_est, d_gt, noisy)
            rows.append((o.category, rot, tr, ok, reg.ok, vsd))
            by_cat[o.category].append(ok)
        i += 1
    return rows, by_cat


def _speed_setup():
    pm_ = build_object("kettle", 0).subdivided(50_000)
    K = Intrinsics.from_fov(640, 480, 60)
    T_wc = look_at(np.array([0.45, -0.25, 0.35]), np.array([0.0, 0.0, 0.08]))
    T_cw = invert(T_wc)
    v_cam = pm_.vertices @ T_cw[:3, :3].T + T_cw[:3, 3]
    obs = RaycastRenderer([RenderMesh(v_cam, pm_.faces, 1)]).render(K, [np.eye(4)])
    rng = np.random.default_rng(0)
    d = obs.depth[0].astype(np.float64)
    noisy = np.where(d > 0, d + rng.normal(0, 0.002, d.shape), 0.0).astype(np.float32)
    observed = point_map(noisy, K)[obs.hit[0]]
    P = random_perturbation(rng, 10.0, 0.03, v_cam.mean(0))
    v_pert = v_cam @ P[:3, :3].T + P[:3, 3]
    up = T_cw[:3, :3] @ np.array([0.0, 0.0, 1.0])
    return pm_, K, v_pert, observed, up


def ours_once(pm_, K, v_pert, observed, up, profile: str = "robust") -> float:
    t = time.perf_counter()
    reg = register(v_pert, pm_.faces, observed, K, PROFILES[profile])
    v_reg = v_pert @ reg.T[:3, :3].T + reg.T[:3, 3]
    mv = render_views(v_reg, pm_.faces, up, face_part=pm_.face_part)
    fuse(mv.renderer, mv.result, mv.result.part == pm_.part_names.index("spout") + 1)
    return time.perf_counter() - t


def naive_once(pm_, K, v_pert, observed, up) -> float:
    """Same work, written naively: ICP as ours (open3d, the fast profile), but trimesh rays per view, a per-pixel Python loop
    to gather hit points, and DBSCAN on every raw point."""
    t = time.perf_counter()
    reg = register(v_pert, pm_.faces, observed, K, PROFILES["fast"])
    v_reg = v_pert @ reg.T[:3, :3].T + reg.T[:3, 3]
    mesh = trimesh.Trimesh(v_reg, pm_.faces, process=False)
    from services.grounder.config import ViewSettings
    from services.grounder.views import view_poses

    lo, hi = v_reg.min(0), v_reg.max(0)
    cfg = ViewSettings()
    Kv = cfg.intrinsics()
    spout = pm_.part_names.index("spout")
    pts = []
    for T in view_poses((lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2, up, cfg):
        uu, vv = np.meshgrid(np.arange(Kv.width), np.arange(Kv.height))
        d = np.stack([(uu - Kv.cx) / Kv.fx, (vv - Kv.cy) / Kv.fy, np.ones_like(uu, float)], -1).reshape(-1, 3)
        dirs = d @ T[:3, :3].T
        tri, _ray, loc = mesh.ray.intersects_id(
            np.broadcast_to(T[:3, 3], dirs.shape), dirs, multiple_hits=False, return_locations=True
        )
        for k in range(len(tri)):  # unvectorised gathering
            if pm_.face_part[tri[k]] == spout:
                pts.append(loc[k])
    pts = np.array(pts)
    labels = DBSCAN(eps=0.04 * float(np.linalg.norm(hi - lo)), min_samples=3).fit(pts).labels_
    _ = pts[labels == np.bincount(labels[labels >= 0]).argmax()]
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description="GROW² grounding benchmark")
    ap.add_argument("--quick", action="store_true", help="a subset in well under 45 s")
    ap.add_argument("--scenes", type=int, default=None)
    ap.add_argument("--registrations", type=int, default=None)
    args = ap.parse_args()
    n_scenes = args.scenes or (6 if args.quick else 50)
    n_reg = args.registrations or (15 if args.quick else 200)
    t0 = time.perf_counter()

    res, occ, count = iou_study(n_scenes)
    print(f"== Region IoU on {n_scenes} scenes ({count} regions; oracle reconstruction, K = 8 views) ==")
    print_table("all objects", res)
    print_table("occluded objects (visible < 80 %)", occ)
    mv, _sv = (
        np.mean(
            res[(CONDITIONS[0], ROLES[0])] + res[(CONDITIONS[0], ROLES[1])] + res[(CONDITIONS[0], ROLES[2])]
        ),
        0,
    )
    occ_mv = np.mean([x for r in ROLES for x in occ.get((CONDITIONS[0], r), [])] or [np.nan])
    occ_sv = np.mean([x for r in ROLES for x in occ.get((CONDITIONS[3], r), [])] or [np.nan])
    c_db = np.mean([x for r in ROLES for x in res[(CONDITIONS[4], r)]])
    c_raw = np.mean([x for r in ROLES for x in res[(CONDITIONS[5], r)]])
    print(
        f"\ntargets: oracle mean IoU {mv:.3f} (>= 0.90: {'PASS' if mv >= 0.9 else 'FAIL'}); "
        f"occluded multi-view - single view {occ_mv - occ_sv:+.3f} (>= +0.15: "
        f"{'PASS' if occ_mv - occ_sv >= 0.15 else 'FAIL'}); corrupted DBSCAN - raw {c_db - c_raw:+.3f} "
        f"(> 0: {'PASS' if c_db > c_raw else 'FAIL'})"
    )

    for profile in ("robust", "fast"):
        rows, by_cat = registration_study(n_reg, profile)
        succ = np.mean([r[3] for r in rows])
        print(
            f"\n== Registration ({profile} profile): {len(rows)} objects, perturbation <= 15 deg / 5 cm, "
            "2 mm depth noise =="
        )
        print(
            f"success (rot <= 3 deg mod symmetry and trans <= 5 mm): {succ:.1%} "
            f"(>= 95%: {'PASS' if succ >= 0.95 else 'FAIL'})"
        )
        print(
            f"median rotation error {np.median([r[1] for r in rows]):.2f} deg, median translation error "
            f"{np.median([r[2] for r in rows]) * 1000:.2f} mm; flagged not ok by the registrar: "
            f"{sum(not r[4] for r in rows)}; failures by category: "
            + (
                ", ".join(
                    f"{c} {sum(not x for x in v)}/{len(v)}" for c, v in sorted(by_cat.items()) if not all(v)
                )
                or "none"
            )
        )
        fails = [r for r in rows if not r[3]]
        print(
            f"VSD < 0.3 (tau 5 mm): {np.mean([r[5] < 0.3 for r in rows]):.1%}; strict failures the camera "
            f"cannot tell from the truth (VSD < 0.3): {sum(r[5] < 0.3 for r in fails)}/{len(fails)}, "
            f"their VSD max {max([r[5] for r in fails], default=0.0):.2f}"
        )

    setup = _speed_setup()
    reps = 3 if args.quick else 7
    times = {}
    for profile in ("robust", "fast"):
        ours_once(*setup, profile)
        times[profile] = [ours_once(*setup, profile) for _ in range(reps)]
    naive = naive_once(*setup)
    print(
        f"\n== Speed per object: ICP + 8 views at 640x480 + back-projection + DBSCAN, {len(setup[0].faces)} faces =="
    )
    for profile, ts in times.items():
        o = float(np.median(ts))
        print(
            f"ours ({profile:6s}) median {o * 1000:7.1f} ms (min {min(ts) * 1000:.1f})   target <= 250 ms: "
            f"{'PASS' if o <= 0.25 else 'FAIL'}   speed-up over naive {naive / o:.1f}x "
            f"(>= 5x: {'PASS' if naive / o >= 5 else 'FAIL'})"
        )
    print(f"naive           {naive * 1000:7.1f} ms")
    print(f"\ntotal {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
