"""Reconstructor settings (env prefix ``RECONSTRUCTOR_``).

``backend`` is the server's default (a request may pick another with ``options.reconstructor``):
``classical`` (embedded default: the observed partial points extruded to the support plane, an alpha shape;
see ``backends/classical.py`` for what it cannot recover), ``oracle`` (the scene kit's true mesh, scene-kit
requests only, marked in results) or ``sam3d`` (Meta's SAM 3D Objects, GPU servers; ``sam3d_config`` is the
pipeline yaml of its local checkpoints).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.errors import InvalidInputError

Backend = Literal["classical", "oracle", "sam3d"]


class ReconstructorSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="RECONSTRUCTOR_", extra="ignore")

    backend: Backend = "classical"
    sam3d_config: Path | None = None
    oracle_max_rot_deg: float = Field(0.0, ge=0, le=90)
    oracle_max_trans: float = Field(0.0, ge=0, le=0.5)

    def build(self, name: str):
        """The backend ``name`` (the oracle is built per request from the scene's truth, so None)."""
        if name == "classical":
            from services.reconstructor.backends.classical import ClassicalReconstructor

            return ClassicalReconstructor()
        if name == "sam3d":
            if self.sam3d_config is None:
                raise InvalidInputError(
                    "RECONSTRUCTOR_SAM3D_CONFIG", "the sam3d backend needs its config path"
                )
            from services.reconstructor.backends.sam3d import Sam3DReconstructor

            return Sam3DReconstructor(str(self.sam3d_config))
        if name == "oracle":
            return None
        raise InvalidInputError("options.reconstructor", f"unknown backend {name!r}")
