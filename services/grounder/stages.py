"""The grounder service's stages: register each reconstructed mesh to the observation and render its K
views; then back-project each region's part masks, union and DBSCAN (one fan-out item per region)."""

from __future__ import annotations

import numpy as np

from services.common.camera import Intrinsics, invert, transform_points
from services.common.observation import load_observation, observation_record
from services.common.stage_io import FuseOut, ReconstructOut, RegisterOut, SegmentPartsOut, State
from services.grounder.config import PROFILES, ViewSettings
from services.grounder.export import mesh_files, points_ply
from services.grounder.registration import register
from services.grounder.views import render_views


def register_and_render(ctx, state: State, item: str | None) -> dict:
    """``item`` = role. ICP of the mesh rendered from the observing camera to the observed points (a failed
    registration is reported and not applied), then ``options.n_views`` views around the mesh: rgb, depth,
    triangle ids and barycentrics (an ``.npz`` artifact), poses T_camera_view and their intrinsics."""
    rec = ReconstructOut.items(state)[item]
    for outputs in reversed(state.previous()):  # the closed loop kept this object and its mesh
        same = outputs.get(f"reconstruct/{item}", {}).get("mesh") == rec.mesh
        if same and f"register/{item}" in outputs:
            return outputs[f"register/{item}"]
    obs = load_observation(ctx.artifacts, state)
    mask, pm = obs.mask(rec.object), obs.points
    m = ctx.artifacts.get_arrays(rec.mesh)
    v, f = m["vertices"], m["faces"]
    seed = state.seed
    warnings = []
    profile = PROFILES[str(state.options.get("registration", "robust"))]
    reg = register(v, f, pm[mask], obs.intrinsics, profile, seed=seed)
    if reg.ok:
        v = v @ reg.T[:3, :3].T + reg.T[:3, 3]
    else:
        warnings.append(f"registration of {rec.object} not used: {reg.reason}")
    up = (
        None if obs.T_world_camera is None else invert(obs.T_world_camera)[:3, :3] @ np.array([0.0, 0.0, 1.0])
    )
    mv = render_views(v, f, up, ViewSettings(n_views=int(state.options.get("n_views", 8))))
    r = mv.result
    views = ctx.artifacts.put_arrays(
        rgb=r.rgb, depth=r.depth, triangle=r.triangle, bary=r.bary, poses=np.stack(mv.poses)
    )
    files = mesh_files(v, f)
    world = {}
    if obs.T_world_camera is not None:
        wf = mesh_files(transform_points(obs.T_world_camera, v), f, frame="base")
        world = {
            "mesh_ply_world": ctx.artifacts.put(wf["ply"], "application/x-ply"),
            "mesh_glb_world": ctx.artifacts.put(wf["glb"], "model/gltf-binary"),
        }
    return RegisterOut(
        object=rec.object,
        registration=reg.to_dict(),
        mesh=ctx.artifacts.put_arrays(vertices=v, faces=f),
        mesh_ply=ctx.artifacts.put(files["ply"], "application/x-ply"),
        mesh_glb=ctx.artifacts.put(files["glb"], "model/gltf-binary"),
        views=views,
        poses=[p.tolist() for p in mv.poses],
        intrinsics=mv.intrinsics.model_dump(),
        warnings=warnings,
        **world,
    ).dump()


def fuse(ctx, state: State, item: str | None) -> dict:
    """``item`` = region key → region summary + artifacts (``.npz`` and PLY, camera and world frame). With
    ``options.grounding = "single-view"`` the region is the observed part mask back-projected through the
    observed depth and cleaned by the same DBSCAN (no triangle ids: it is not on the mesh)."""
    from services.common.render import RaycastRenderer, RenderMesh, RenderResult
    from services.grounder.fusion import fuse as fuse_masks

    spec = SegmentPartsOut.of(state).regions[item]
    masks = ctx.artifacts.get_arrays(spec.masks)["masks"]
    if state.options.get("grounding", "multi-view") == "single-view":
        from services.grounder.single_view import single_view_region

        obs = load_observation(ctx.artifacts, state)
        pts = obs.points[obs.mask(spec.object)]
        pts = pts[np.isfinite(pts).all(axis=1)]
        diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))) if len(pts) else 0.1
        region = single_view_region(obs.points, masks[0], obs.intrinsics, max(diag, 1e-3))
    else:
        reg = RegisterOut.items(state)[spec.role]
        mesh = ctx.artifacts.get_arrays(reg.mesh)
        views = ctx.artifacts.get_arrays(reg.views)
        renderer = RaycastRenderer([RenderMesh(mesh["vertices"], mesh["faces"], 1)])
        poses = list(views["poses"])
        result = RenderResult(
            renderer, Intrinsics(**reg.intrinsics), poses, views["depth"], views["triangle"], views["bary"]
        )
        region = fuse_masks(renderer, result, masks)
    normal = region.mean_normal()  # of every point, like the centroid, OBB and area
    region = region.thinned(float(state.options.get("region_voxel", 0.0)))
    T = observation_record(state).T_world_camera
    if T is not None:
        region.with_world(np.asarray(T, dtype=np.float64))
    arrays = {
        "points": region.points,
        "normals": region.normals,
        "triangle_ids": region.triangle_ids,
    }
    if region.points_world is not None:
        arrays |= {"points_world": region.points_world, "normals_world": region.normals_world}
    out = {
        "object": spec.object,
        "part": spec.part,
        "points": len(region.points),
        "area_m2": region.area,
        "centroid_camera": region.centroid.tolist(),
        "obb_camera": region.obb.to_dict(),
        "mean_normal_camera": normal.tolist(),
        "stats": region.stats,
        "data": ctx.artifacts.put_arrays(**arrays),
        "ply_camera": ctx.artifacts.put(points_ply(region.points, region.normals), "application/x-ply"),
    }
    if region.points_world is not None:
        Tw = np.asarray(T, dtype=np.float64)
        out |= {
            "centroid_world": (Tw[:3, :3] @ region.centroid + Tw[:3, 3]).tolist(),
            "obb_world": region.obb_world.to_dict(),
            "mean_normal_world": (Tw[:3, :3] @ normal).tolist(),
            "ply_world": ctx.artifacts.put(
                points_ply(region.points_world, region.normals_world), "application/x-ply"
            ),
        }
    return FuseOut(**out).dump()
