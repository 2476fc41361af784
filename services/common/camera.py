"""Pinhole cameras and SE(3) helpers.

Conventions (docs/architecture.md, "Conventions"): metres; the camera frame is OpenCV (x right, y down, z forward);
``T_a_b`` is a 4×4 matrix mapping points of frame b into frame a. Pixel (u, v) = (column, row) has
its centre at integer image coordinates, so a pixel's ray is K⁻¹ [u, v, 1] (the convention of OpenCV
and of open3d's ``create_from_depth_image``): back-projection is x = (u − cx)·z / fx.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.common.errors import InvalidInputError

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class Intrinsics(BaseModel):
    """Pinhole intrinsics in pixels (fx, fy, cx, cy, or a 3×3 ``K`` instead); ``width``/``height`` in pixels
    of the colour image, to which the depth must be registered (same pixel grid)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    fx: PositiveFloat
    fy: PositiveFloat
    cx: Annotated[float, Field(allow_inf_nan=False)]
    cy: Annotated[float, Field(allow_inf_nan=False)]
    width: Annotated[int, Field(gt=0, le=16384)]
    height: Annotated[int, Field(gt=0, le=16384)]

    @model_validator(mode="before")
    @classmethod
    def _from_matrix(cls, data: Any) -> Any:
        """Also accept ``{"K": 3×3 camera matrix, "width", "height"}`` (zero skew, last row 0 0 1)."""
        if not isinstance(data, dict) or "K" not in data:
            return data
        data = dict(data)
        k = data.pop("K")
        try:
            m = np.asarray(k, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("K must be a 3×3 matrix of numbers") from None
        if m.shape != (3, 3) or not np.isfinite(m).all():
            raise ValueError(f"K must be a finite 3×3 matrix, got shape {m.shape}")
        if abs(m[0, 1]) > 1e-9 or abs(m[1, 0]) > 1e-9 or not np.allclose(m[2], [0, 0, 1]):
            raise ValueError("K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)")
        given = {k2 for k2 in ("fx", "fy", "cx", "cy") if k2 in data}
        if given:
            raise ValueError(f"give K or {', '.join(sorted(given))}, not both")
        data.update(fx=m[0, 0], fy=m[1, 1], cx=m[0, 2], cy=m[1, 2])
        return data

    @model_validator(mode="after")
    def _principal_point_plausible(self) -> Intrinsics:
        # A crop's principal point may lie outside the crop, but not absurdly far from it.
        if not (-self.width <= self.cx <= 2 * self.width and -self.height <= self.cy <= 2 * self.height):
            raise ValueError(
                f"principal point ({self.cx}, {self.cy}) is implausible for a {self.width}x{self.height} image"
            )
        return self

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def downscaled(self, factor: int) -> Intrinsics:
        """The same camera at 1/``factor`` resolution (for cheap low-resolution estimates)."""
        if factor <= 1:
            return self
        return Intrinsics(
            fx=self.fx / factor,
            fy=self.fy / factor,
            cx=self.cx / factor,
            cy=self.cy / factor,
            width=max(1, self.width // factor),
            height=max(1, self.height // factor),
        )

    @classmethod
    def from_fov(cls, width: int, height: int, fov_x_deg: float) -> Intrinsics:
        """Square pixels, principal point at the image centre, horizontal field of view in degrees."""
        f = (width / 2.0) / math.tan(math.radians(fov_x_deg) / 2.0)
        return cls(fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width, height=height)


def validate_pose(T: np.ndarray | list, field: str = "pose") -> np.ndarray:
    """Return ``T`` as a (4, 4) float64 rigid transform or raise :class:`InvalidInputError`."""
    try:
        M = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(field, f"not a numeric 4x4 matrix ({exc})") from exc
    if M.shape != (4, 4):
        raise InvalidInputError(field, f"expected shape (4, 4), got {M.shape}")
    if not np.all(np.isfinite(M)):
        raise InvalidInputError(field, "contains NaN or infinite values")
    if not np.allclose(M[3], [0, 0, 0, 1], atol=1e-6):
        raise InvalidInputError(field, "last row must be [0, 0, 0, 1]")
    R = M[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise InvalidInputError(field, "rotation block is not a proper rotation")
    return M


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a (4, 4) rigid transform."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply (4, 4) ``T`` to (..., 3) points."""
    return points @ T[:3, :3].T + T[:3, 3]


def rot_z(angle: float) -> np.ndarray:
    """(4, 4) rotation about +z by ``angle`` radians."""
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def translation(xyz: np.ndarray | list) -> np.ndarray:
    """(4, 4) pure translation."""
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """T_world_camera of an OpenCV camera at ``eye`` (world, m) whose +z axis points at ``target``.

    The image's "down" (+y) points along −``up`` projected onto the image plane (default up = +z).
    """
    eye = np.asarray(eye, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    z = target - eye
    norm = np.linalg.norm(z)
    if norm < 1e-9:
        raise InvalidInputError("eye", "camera position coincides with its look-at target")
    z /= norm
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:  # looking straight along up: pick any horizontal x
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def pixel_rays(intr: Intrinsics) -> np.ndarray:
    """(H, W, 3) float64 ray directions in the camera frame with z = 1 (so ray length t = z-depth)."""
    u = np.arange(intr.width, dtype=np.float64)
    v = np.arange(intr.height, dtype=np.float64)
    uu, vv = np.meshgrid(u, v)
    return np.stack([(uu - intr.cx) / intr.fx, (vv - intr.cy) / intr.fy, np.ones_like(uu)], axis=-1)


def project(intr: Intrinsics, points_cam: np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame points → (..., 2) pixel coordinates (u, v); z must be > 0."""
    z = points_cam[..., 2]
    return np.stack(
        [intr.fx * points_cam[..., 0] / z + intr.cx, intr.fy * points_cam[..., 1] / z + intr.cy], axis=-1
    )


def depth_to_points(depth: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """(H, W) z-depth in metres (0 or NaN = missing) → (H, W, 3) camera-frame point map, NaN where missing."""
    depth = np.asarray(depth)
    if depth.shape != (intr.height, intr.width):
        raise InvalidInputError(
            "depth", f"shape {depth.shape} does not match intrinsics {intr.height}x{intr.width}"
        )
    z = depth.astype(np.float64)
    z = np.where(np.isfinite(z) & (z > 0), z, np.nan)
    return pixel_rays(intr) * z[..., None]
