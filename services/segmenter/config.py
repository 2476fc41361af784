"""Segmenter settings (env prefix ``SEGMENTER_``) and the backend they pick.

``backend``: ``oracle`` (embedded default: the scene kit's label images and true part labels rendered in
each view; scene-kit requests only) or ``sam3`` (transformers ``Sam3Model`` from the local ``model_dir``).
``fallback``: ask the reasoner's VLM for boxes when a text prompt finds nothing (needs a VLM that answers
box prompts, such as the local Qwen3-VL).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.errors import InvalidInputError


class SegmenterSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="SEGMENTER_", extra="ignore")

    backend: Literal["oracle", "sam3"] = "oracle"
    model_dir: Path | None = None
    device: str = "cpu"
    score_threshold: float = Field(0.5, ge=0, le=1)
    mask_threshold: float = Field(0.5, ge=0, le=1)
    fallback: bool = True

    @property
    def label(self) -> str:
        return (
            f"sam3 ({Path(str(self.model_dir)).name})" if self.backend == "sam3" else "oracle (scene labels)"
        )

    def build(self):
        """The SAM3 segmenter (None for ``oracle``, which is built per request from the scene's labels)."""
        if self.backend != "sam3":
            return None
        if self.model_dir is None:
            raise InvalidInputError("SEGMENTER_MODEL_DIR", "the sam3 backend needs a local model folder")
        from services.segmenter.backends.sam3 import Sam3Segmenter

        return Sam3Segmenter(self.model_dir, self.device, self.score_threshold, self.mask_threshold)
