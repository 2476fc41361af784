"""Benchmark: 8 views at 640×480 of a ~50k-face mesh, project renderer vs a naive trimesh baseline.

The project renderer (open3d RaycastingScene, one batched cast, vectorised gathers) is timed twice:
geometry outputs (depth, triangle ids, barycentrics, instance/part ids: what grounding needs) and
all outputs (plus camera-frame normals and the shaded colour image, computed on first access). The
baseline casts the same rays with trimesh's ray interface (Embree via embreex when installed) one
view at a time and fills depth and triangle ids only. Both run in this process on the same rays; the
script checks that they agree and prints the times and ratios. Target: 8 views ≤ 0.2 s on 2 cores.

    python bench/render.py [--repeats 5] [--faces 50000]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import trimesh
from trimesh.remesh import subdivide

from services.common.camera import Intrinsics, look_at, pixel_rays
from services.common.render import RaycastRenderer, RenderMesh
from services.simulator.objects import build_object


def bench_mesh(min_faces: int) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A kettle subdivided to at least ``min_faces`` faces (object frame) and its (F,) part labels."""
    pm = build_object("kettle", 0)
    v, f, part = pm.vertices, pm.faces, pm.face_part
    while len(f) < min_faces:
        v, f, idx = subdivide(v, f, return_index=True)
        new_part = np.empty(len(f), dtype=part.dtype)
        for old, new in idx.items():
            new_part[new] = part[old]
        part = new_part
    return trimesh.Trimesh(v, f, process=False), part


def views(n: int = 8) -> list[np.ndarray]:
    """``n`` cameras on a ring at 30° elevation, 0.42 m from the mesh centre (the object fills the view, as in grounding), looking at it."""
    out = []
    for k in range(n):
        a = 2 * np.pi * k / n
        out.append(
            look_at(np.array([0.36 * np.cos(a), 0.36 * np.sin(a), 0.2 + 0.08]), np.array([0, 0, 0.08]))
        )
    return out


def naive(mesh: trimesh.Trimesh, K: Intrinsics, poses: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """trimesh ray casting, one view at a time: (N, H, W) depth and triangle ids."""
    d_cam = pixel_rays(K).reshape(-1, 3)
    depth = np.zeros((len(poses), K.height * K.width), np.float32)
    tri = np.full((len(poses), K.height * K.width), -1, np.int64)
    for i, T in enumerate(poses):
        dirs = d_cam @ T[:3, :3].T
        origins = np.broadcast_to(T[:3, 3], dirs.shape)
        idx, ray, loc = mesh.ray.intersects_id(origins, dirs, multiple_hits=False, return_locations=True)
        tri[i, ray] = idx
        depth[i, ray] = (loc - T[:3, 3]) @ T[:3, 2]
    return depth.reshape(len(poses), K.height, K.width), tri.reshape(len(poses), K.height, K.width)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--faces", type=int, default=50_000)
    args = ap.parse_args()
    mesh, part = bench_mesh(args.faces)
    K = Intrinsics.from_fov(640, 480, 60)
    poses = views(8)
    r = RaycastRenderer([RenderMesh(mesh.vertices, mesh.faces, 1, face_part=part + 1)])
    r.render(K, poses)  # warm-up
    geo, full = [], []
    for _ in range(args.repeats):
        t = time.perf_counter()
        out = r.render(K, poses)
        geo.append(time.perf_counter() - t)
        _ = out.rgb, out.normal
        full.append(time.perf_counter() - t)
    t = time.perf_counter()
    d_naive, tri_naive = naive(mesh, K, poses)
    base = time.perf_counter() - t
    both = out.hit & (tri_naive >= 0)
    agree = float((out.triangle[both] == tri_naive[both]).mean())
    depth_err = float(np.abs(out.depth[both] - d_naive[both]).max())
    engine = type(mesh.ray).__module__
    g, f = statistics.median(geo), statistics.median(full)
    print(
        f"mesh: {len(mesh.faces)} faces; 8 views at 640x480 = {8 * 640 * 480:,} rays; coverage {out.hit.mean():.1%}"
    )
    print(
        f"project renderer, geometry outputs: median {g * 1000:7.1f} ms (min {min(geo) * 1000:.1f}) over {args.repeats}"
    )
    print(f"project renderer, all outputs:      median {f * 1000:7.1f} ms (min {min(full) * 1000:.1f})")
    print(f"naive baseline ({engine}, depth+ids): {base * 1000:7.1f} ms")
    print(f"speed-up vs naive: geometry {base / g:4.1f}x, all outputs {base / f:4.1f}x")
    print(
        f"target 8 views <= 200 ms: geometry {'PASS' if g <= 0.2 else 'FAIL'}, all outputs {'PASS' if f <= 0.2 else 'FAIL'}"
    )
    print(
        f"agreement where both hit: triangle ids {agree:.4%}, max depth difference {depth_err * 1000:.3f} mm"
    )


if __name__ == "__main__":
    main()
