"""Reconstruction backends, picked by name (``RECONSTRUCTOR_BACKEND``, or a request's
``options.reconstructor``) from ``BACKENDS`` (name → ``"module:Class"``; imported only when picked)."""

from __future__ import annotations

from services.reconstructor.backends.base import Reconstruction, Reconstructor, ReconstructorBackend

BACKENDS: dict[str, str] = {
    "classical": "services.reconstructor.backends.classical:ClassicalReconstructor",
    "oracle": "services.reconstructor.backends.oracle:OracleBackend",
    "sam3d": "services.reconstructor.backends.sam3d:Sam3DReconstructor",
}

__all__ = ["BACKENDS", "Reconstruction", "Reconstructor", "ReconstructorBackend"]
