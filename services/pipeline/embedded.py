"""Embedded mode: the whole GROW² pipeline in-process on the embedded default backends.

Stages (DESIGN.md §2): enumerate objects → segment objects → list parts (fan-out) → select tool and parts →
reconstruct tool and target (fan-out) → register → render K views → segment parts per view → fuse →
plan. On a scene-kit scene the embedded default is: object names and masks from the scene's label images
(oracle segmenter), parts and selection from the offline knowledge reasoner, the classical reconstructor
(or the oracle one), the real registration / rendering / fusion, part masks in the views from the scene's
true part labels rendered at the same poses (oracle), and the real planner. Every result names its backends.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import trimesh

from services.common.camera import invert, transform_points
from services.common.render import RaycastRenderer, RenderMesh
from services.grounder.core import point_normals, render_views
from services.grounder.fusion import FusionError, fuse
from services.grounder.pointmap import point_map
from services.grounder.registration import register
from services.planner.core import PLANNED_TASKS, plan_tool_use
from services.planner.keyposes import RegionGeometry
from services.reasoner.knowledge import Candidate, list_parts, select
from services.reconstructor.backends.classical import ClassicalReconstructor
from services.reconstructor.backends.oracle import OracleReconstructor
from services.simulator.scene import Scene


@dataclass
class StageTimer:
    """Accumulates wall time per stage name: ``with timer("fuse"): ...``."""

    timings: dict = field(default_factory=dict)

    @contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        t = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t


def ground_scene(
    scene: Scene, reconstructor: str = "classical", n_views: int = 8, plan: bool = True, seed: int = 0
) -> dict:
    """Run the pipeline on a scene-kit scene (observation rendered from it); returns the result record and,
    under ``"_arrays"``, the regions and meshes for figures."""
    from services.grounder.views import ViewConfig

    timer, warnings = StageTimer(), []
    with timer("observe"):
        obs = scene.render()
        rgb, depth, inst = obs.rgb[0], obs.depth[0], obs.instance[0]
        K, T_wc = scene.intrinsics, scene.T_world_camera
        pm = point_map(depth, K)
        normals = point_normals(pm)
    by_id = {o.instance_id: o for o in scene.objects}
    with timer("segment objects"):  # oracle segmenter: the scene's instance image, names = categories
        names = {o.instance_id: o.category for o in scene.objects}
        masks = {i: inst == i for i in names}
    with timer("list parts"), ThreadPoolExecutor(4) as pool:
        parts = dict(zip(names, pool.map(lambda i: list_parts(names[i]), names), strict=True))
    with timer("select"):
        cands = [Candidate(names[i], parts[i], pm[masks[i]], normals[masks[i]]) for i in names]
        sel = select(scene.instruction, cands)
    tool_id = next(i for i in names if names[i] == sel.tool)
    target_id = next(i for i in names if names[i] == sel.target)
    recon = OracleReconstructor.from_scene(scene) if reconstructor == "oracle" else ClassicalReconstructor()

    def reconstruct(i: int):
        return recon.reconstruct(rgb, pm, masks[i], K, seed=seed)

    with timer("reconstruct"), ThreadPoolExecutor(2) as pool:
        meshes = dict(zip((tool_id, target_id), pool.map(reconstruct, (tool_id, target_id)), strict=True))
    up = invert(T_wc)[:3, :3] @ np.array([0.0, 0.0, 1.0])
    regions, reg_info = {}, {}
    cfg = ViewConfig(n_views=n_views)
    jobs = [
        (tool_id, sel.grasp_part, "tool_grasp"),
        (tool_id, sel.function_part, "tool_function"),
        (target_id, sel.target_part, "target_function"),
    ]
    views = {}
    for oid in (tool_id, target_id):
        with timer("register"):
            rec = meshes[oid]
            reg = register(rec.vertices, rec.faces, pm[masks[oid]], K, seed=seed)
            reg_info[names[oid]] = {
                "ok": reg.ok,
                "fitness": reg.fitness,
                "inlier_rmse": reg.inlier_rmse,
                "reason": reg.reason,
            }
            if reg.ok:
                meshes[oid] = rec.transformed(reg.T)
            else:
                warnings.append(f"registration of {names[oid]} not used: {reg.reason}")
        with timer("render views"):
            m = meshes[oid]
            views[oid] = render_views(m.vertices, m.faces, up, cfg)
    for oid, part, key in jobs:
        with timer("segment parts"):  # oracle: the true part labels rendered at the same view poses
            o = by_id[oid]
            whole = part == o.category  # "the object itself" (a ruler) is its own part
            if not whole and part not in o.mesh.part_names:
                warnings.append(f"{key}: {o.category} has no part {part!r} in the scene's labels")
                continue
            T_co = invert(T_wc) @ o.T_world_object
            true = RaycastRenderer(
                [
                    RenderMesh(
                        transform_points(T_co, o.mesh.vertices), o.mesh.faces, 1, None, o.mesh.face_part + 1
                    )
                ]
            )
            mv = views[oid]
            truth = true.render(mv.intrinsics, mv.poses)
            label = truth.hit if whole else truth.part == o.mesh.part_names.index(part) + 1
            part_masks = label & mv.result.hit
        with timer("fuse"):
            try:
                regions[key] = fuse(mv.renderer, mv.result, part_masks).with_world(T_wc)
            except FusionError as exc:
                warnings.append(f"{key}: {exc}")
    result = {
        "instruction": scene.instruction,
        "selection": sel.model_dump(),
        "objects": {names[i]: {"parts": parts[i], "pixels": int(masks[i].sum())} for i in names},
        "registration": reg_info,
        "regions": {
            k: {
                "centroid_world": r.centroid.tolist()
                if r.points_world is None
                else r.points_world.mean(0).tolist(),
                "points": len(r.points),
                "area_m2": r.area,
                "obb_world": r.obb_world.to_dict(),
                "stats": r.stats,
            }
            for k, r in regions.items()
        },
        "backends": {
            "segmenter": "oracle (scene labels)",
            "reasoner": "knowledge",
            "reconstructor": reconstructor,
            "part_masks": "oracle (rendered scene labels)",
        },
        "answer_key": {
            "acceptable_tools": [a["category"] for a in scene.acceptable_tools()],
            "task": scene.task,
        },
        "warnings": warnings,
    }
    if plan and sel.task_type in PLANNED_TASKS and len(regions) == 3:
        with timer("plan"):

            def world_mesh(oid: int) -> trimesh.Trimesh:
                m = meshes[oid]
                return trimesh.Trimesh(transform_points(T_wc, m.vertices), m.faces, process=False)

            others = np.concatenate(
                [transform_points(T_wc, pm[masks[i]]) for i in names if i not in (tool_id, target_id)]
                or [np.zeros((0, 3))]
            )
            others = others[np.isfinite(others).all(axis=1)]
            geo = {k: RegionGeometry.from_region(r) for k, r in regions.items()}
            try:
                from services.planner.motion import MotionConfig

                plan_out = plan_tool_use(
                    sel.task_type,
                    world_mesh(tool_id),
                    world_mesh(target_id),
                    geo["tool_grasp"],
                    geo["tool_function"],
                    geo["target_function"],
                    motion=MotionConfig(timeout=20.0),
                    point_cloud=others[::4],
                )
                result["plan"] = plan_out.to_dict()
            except Exception as exc:
                warnings.append(f"planning failed: {exc}")
    elif plan:
        warnings.append(f"no motion plan: task type {sel.task_type!r} or missing regions")
    result["timings"] = timer.timings
    result["_arrays"] = {
        "rgb": rgb,
        "masks": masks,
        "tool_id": tool_id,
        "target_id": target_id,
        "regions": regions,
        "K": K,
        "T_wc": T_wc,
    }
    return result
