"""Reconstructor settings (env prefix ``RECONSTRUCTOR_``).

``backend`` is the server's default (a request may pick another with ``options.reconstructor``):
``classical`` (embedded default: the observed partial points extruded to the support plane, an alpha shape;
see ``backends/classical.py`` for what it cannot recover), ``oracle`` (the scene kit's true mesh, scene-kit
requests only, marked in results) or ``sam3d`` (Meta's SAM 3D Objects, GPU servers; ``sam3d_config`` is the
pipeline yaml of its local checkpoints).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.errors import InvalidInputError
from services.reconstructor.backends import BACKENDS, ReconstructorBackend

Backend = Literal["classical", "oracle", "sam3d"]


class ReconstructorSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="RECONSTRUCTOR_", extra="ignore")

    backend: Backend = "classical"
    sam3d_config: Path | None = None
    oracle_max_rot_deg: float = Field(0.0, ge=0, le=90)
    oracle_max_trans: float = Field(0.0, ge=0, le=0.5)

    def backend_class(self, name: str) -> type:
        if name not in BACKENDS:
            raise InvalidInputError(
                "options.reconstructor", f"unknown backend {name!r} (one of {', '.join(BACKENDS)})"
            )
        mod, _, attr = BACKENDS[name].partition(":")
        return getattr(importlib.import_module(mod), attr)

    def build(self, name: str) -> ReconstructorBackend:
        """The backend ``name`` (imports only its module)."""
        return self.backend_class(name).from_settings(self)
