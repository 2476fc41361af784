"""Reconstruction backends, picked by name (imported only when picked)."""

from __future__ import annotations

from services.reconstructor.backends.base import Reconstruction, Reconstructor

__all__ = ["Reconstruction", "Reconstructor"]
