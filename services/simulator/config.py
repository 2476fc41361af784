"""Scene-kit settings: the workcell's geometry and the scene sampler's ranges (metres, degrees, pixels).

A plain frozen dataclass: scenes are sampled deterministically from (task, seed, occlusion) with these
defaults, so the same request gives the same scene everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SceneSettings:
    """Geometry of the workcell and the sampling ranges (metres, degrees)."""

    table_x: tuple[float, float] = (-0.25, 1.05)
    table_y: tuple[float, float] = (-0.65, 0.65)
    table_thickness: float = 0.04
    reach: tuple[float, float] = (0.32, 0.72)
    max_bearing_deg: float = 55.0
    clearance: float = 0.01
    image_size: tuple[int, int] = (640, 480)
    fov_x_deg: tuple[float, float] = (55.0, 65.0)
    cam_distance: tuple[float, float] = (0.45, 0.70)
    cam_elevation_deg: tuple[float, float] = (35.0, 62.0)
    occluded_cam_elevation_deg: tuple[float, float] = (28.0, 42.0)  # lower views when occlusion is asked
    cam_azimuth_deg: tuple[float, float] = (-110.0, 110.0)
    min_visible_pixels: int = 150
    placement_attempts: int = 200
    camera_attempts: int = 60
