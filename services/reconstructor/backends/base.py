"""The reconstructor Protocols (``Reconstructor``; the ``ReconstructorBackend`` settings build) and the result
type."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from services.common.camera import Intrinsics
from services.common.errors import InvalidInputError


@dataclass
class Reconstruction:
    """A triangle mesh in the observing camera's frame (OpenCV axes, metres).

    vertices (V, 3) float64, faces (F, 3) int64; ``face_part``/``part_names`` only when the backend knows
    part labels (the oracle); ``backend`` names who made it; ``metadata`` says how (and if it is an oracle).
    """

    vertices: np.ndarray
    faces: np.ndarray
    backend: str
    metadata: dict = field(default_factory=dict)
    face_part: np.ndarray | None = None
    part_names: list[str] | None = None

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int64)
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise InvalidInputError("mesh.faces", f"reconstruction has no faces (shape {self.faces.shape})")
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or not np.isfinite(self.vertices).all():
            raise InvalidInputError("mesh.vertices", "reconstruction vertices must be finite (V, 3)")
        if self.faces.min() < 0 or self.faces.max() >= len(self.vertices):
            raise InvalidInputError("mesh.faces", "vertex index out of range")

    @property
    def diagonal(self) -> float:
        """Bounding-box diagonal in metres."""
        return float(np.linalg.norm(self.vertices.max(0) - self.vertices.min(0)))

    def transformed(self, T: np.ndarray) -> Reconstruction:
        v = self.vertices @ T[:3, :3].T + T[:3, 3]
        return Reconstruction(
            v, self.faces, self.backend, dict(self.metadata), self.face_part, self.part_names
        )


@runtime_checkable
class Reconstructor(Protocol):
    """``reconstruct(rgb (H, W, 3) uint8, point_map (H, W, 3) camera-frame m with NaN, mask (H, W) bool,
    intrinsics, seed) → Reconstruction`` in the camera frame."""

    name: str

    def reconstruct(
        self, rgb: np.ndarray, point_map: np.ndarray, mask: np.ndarray, intrinsics: Intrinsics, seed: int = 0
    ) -> Reconstruction: ...


class ReconstructorBackend(Protocol):
    """What the settings build: binds a :class:`Reconstructor` to an observation. Models return themselves;
    the oracle builds one from the scene's truth. ``serves_images``: works on uploaded images."""

    name: str
    serves_images: bool

    def for_observation(self, obs: Any) -> Reconstructor:
        """The reconstructor for this observation (a :class:`~services.common.observation.Observation`)."""
        ...
