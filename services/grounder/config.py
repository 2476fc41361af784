"""Grounder settings: registration (with its named profiles), the K virtual views, and fusion.

Plain frozen dataclasses (the grounder has no environment settings): a request picks a registration profile
(``options.registration``) and the number of views (``options.n_views``); the rest are the defaults the
benchmarks measure. Lengths in metres, angles in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

from services.common.camera import Intrinsics


@dataclass(frozen=True)
class RegistrationSettings:
    voxel_rel: float = 0.006  # finest voxel as a fraction of the mesh's bounding-box diagonal
    voxel_min: float = 0.001  # m
    scales: tuple[float, ...] = (6.0, 3.0, 1.0)
    max_iterations: tuple[int, ...] = (60, 60, 60)
    global_init: bool = True  # FPFH + RANSAC when the coarse fit is poor
    min_fitness: float = 0.5
    max_rmse_voxels: float = 1.5
    max_correction_rel: float = 0.5  # the correction may not move the mesh by more than this × diagonal
    render_stride: int = 2  # render the mesh at 1/stride resolution for X_M (enough points, 4× cheaper)
    rerender_rounds: int = 2  # re-render X_M at the estimate and run the fine stages again, this many times
    multi_start_deg: float = 10.0  # local multi-start: also try the coarse pose turned ±this about 3 axes
    relative_change: float = 1e-6  # ICP stops when fitness and RMSE change by less than this (relative)
    max_points: int = 2500  # thin the finest clouds to this many points (0: all)
    gicp_polish: bool = False  # a generalized-ICP pass at the finest scale, kept only if it fits better


PROFILES: dict[str, RegistrationSettings] = {
    # Local multi-start and two re-rendered rounds: fewer shallow-valley stops on blobs, boxes, buckets.
    "robust": RegistrationSettings(),
    # No multi-start, one re-rendered round: the old accuracy at ~40 ms less per object.
    "fast": RegistrationSettings(multi_start_deg=0.0, rerender_rounds=1),
}


@dataclass(frozen=True)
class ViewSettings:
    n_views: int = 8
    elevation_deg: float = 35.26
    azimuth_offset_deg: float = 0.0
    width: int = 640
    height: int = 480
    fov_x_deg: float = 50.0
    margin: float = 1.15

    def intrinsics(self) -> Intrinsics:
        return Intrinsics.from_fov(self.width, self.height, self.fov_x_deg)


@dataclass(frozen=True)
class FusionSettings:
    eps_rel: float = 0.04  # DBSCAN eps as a fraction of the object's bounding-box diagonal
    min_samples: int = 3  # on voxels of eps/2
    dbscan: bool = True  # False: the raw union (for the ablation)
    # The paper keeps only the largest cluster (min_cluster_ratio = 1). By default clusters of at least this
    # fraction of the largest one are kept too: DBSCAN still drops small noise blobs, but a part that occurs
    # twice (the two handles of a pot or a rolling pin) is not cut in half.
    min_cluster_ratio: float = 0.35
