"""The paper's one-shot 3D matching baseline (appendix, "ICP"): one demonstration tool per task with
annotated grasp and function regions; each candidate's complete point cloud (from the simulator, as the
paper gives it) is matched to the demonstration by FPFH features + RANSAC, refined by ICP; the best-scoring
candidate is the tool and the demonstration's regions are carried onto it by the estimated rigid transform.

Frames: the demonstration is in its object frame, candidates in the world (table) frame; metres.
Pure logic (open3d, trimesh); the physics benchmark (``services.benchmarks.sim``) plans and executes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh

from services.simulator.objects.library import build_object
from services.simulator.task_table import get_task

# The conventional tool demonstrated for each task (the paper: "in the pounding task, the conventional tool
# is a hammer"); its instance is built with a seed no benchmark scene uses.
DEMO_TOOLS = {"pound": "hammer", "cut": "knife", "lift": "stick", "sweep": "broom", "pour": "kettle"}
DEMO_SEED = 10_007


@dataclass
class Cloud:
    """Surface samples: ``points`` (N, 3) m, ``normals`` (N, 3), ``part`` (N,) part name per sample."""

    points: np.ndarray
    normals: np.ndarray
    part: np.ndarray

    @classmethod
    def sample(cls, mesh: trimesh.Trimesh, part_names: list[str], face_part: np.ndarray, n: int, seed: int):
        pts, fi = trimesh.sample.sample_surface(mesh, n, seed=seed)
        names = np.asarray(part_names, dtype=object)
        return cls(np.asarray(pts), mesh.face_normals[fi], names[np.asarray(face_part)[fi]])


@dataclass
class Match:
    """One candidate's fit: ``T`` (4, 4) maps the demonstration onto it; ``score`` = the smaller of the two
    inlier fractions (demonstration → candidate and back) at ``threshold`` m; ``rmse`` of the inliers."""

    category: str
    T: np.ndarray
    score: float
    rmse: float
    threshold: float


def demonstration(task: str, n: int = 4000) -> tuple[Cloud, str, str]:
    """The task's demonstration tool as a cloud in its object frame, with its (grasp, function) parts."""
    cat = DEMO_TOOLS[task]
    pm = build_object(cat, DEMO_SEED)
    spec = get_task(task).tools[cat]
    return (
        Cloud.sample(pm.to_trimesh(), pm.part_names, pm.face_part, n, DEMO_SEED),
        spec.grasp_part,
        spec.function_part,
    )


def _pcd(points: np.ndarray, normals: np.ndarray | None, voxel: float):
    p = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if normals is not None:
        p.normals = o3d.utility.Vector3dVector(normals)
    d = p.voxel_down_sample(voxel)
    d.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel, max_nn=30))
    f = o3d.pipelines.registration.compute_fpfh_feature(
        d, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100)
    )
    return d, f


def match(demo: Cloud, candidate: Cloud, category: str, seed: int = 0) -> Match:
    """FPFH + RANSAC initial alignment of the demonstration to the candidate, then point-to-plane ICP."""
    reg = o3d.pipelines.registration
    diag = float(np.linalg.norm(np.ptp(demo.points, axis=0)))
    voxel = max(0.03 * diag, 0.003)
    src, fs = _pcd(demo.points, demo.normals, voxel)
    tgt, ft = _pcd(candidate.points, candidate.normals, voxel)
    o3d.utility.random.seed(seed)
    thr = 1.5 * voxel
    ransac = reg.registration_ransac_based_on_feature_matching(
        src,
        tgt,
        fs,
        ft,
        False,
        thr,
        reg.TransformationEstimationPointToPoint(False),
        3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(thr)],
        reg.RANSACConvergenceCriteria(100_000, 0.999),
    )
    icp = reg.registration_icp(
        src, tgt, thr, ransac.transformation, reg.TransformationEstimationPointToPlane()
    )
    T = np.asarray(icp.transformation)
    back = reg.evaluate_registration(tgt, src, thr, np.linalg.inv(T))
    return Match(category, T, float(min(icp.fitness, back.fitness)), float(icp.inlier_rmse), thr)


def carry(demo: Cloud, part: str, T: np.ndarray, onto: Cloud, radius: float) -> np.ndarray:
    """Indices of ``onto``'s samples whose nearest carried demonstration sample (by ``T``) is within
    ``radius`` m and on ``part`` (nearest-neighbour label transfer); the 200 nearest to the carried part's
    centroid when none is."""
    from scipy.spatial import cKDTree

    carried = demo.points @ T[:3, :3].T + T[:3, 3]
    d, nn = cKDTree(carried).query(onto.points, distance_upper_bound=radius)
    hit = np.isfinite(d)
    idx = np.flatnonzero(hit)[demo.part[nn[hit]] == part]
    if len(idx) < 30:
        c = carried[demo.part == part].mean(axis=0)
        idx = np.argsort(np.linalg.norm(onto.points - c, axis=1))[:200]
    return idx


def majority(labels: np.ndarray) -> str:
    names, counts = np.unique(labels, return_counts=True)
    return str(names[int(np.argmax(counts))])
