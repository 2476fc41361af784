"""Segmenter settings (env prefix ``SEGMENTER_``) and the backend they pick.

``backend``: ``oracle`` (embedded default: the scene kit's label images and true part labels rendered in
each view; scene-kit requests only) or ``sam3`` (transformers ``Sam3Model`` from the local ``model_dir``).
``fallback``: when a text prompt finds nothing, ask a VLM for boxes and prompt with them. That VLM is the
segmenter's own (``SEGMENTER_VLM_BACKEND`` = ``qwen3vl`` with ``SEGMENTER_VLM_MODEL_DIR``, or ``openai``
with ``SEGMENTER_VLM_URL`` / ``SEGMENTER_VLM_MODEL``); it must answer Qwen3-VL's ``bbox_2d`` format.
Unset (``none``): no fallback.
``parts``: ``auto`` segments parts with the backend where it can (SAM3, or the oracle on scene-kit
scenes) and otherwise with the CPU geometric part segmenter (``services/segmenter/geometric.py``: the
object's mesh split by shape, for uploaded images without SAM3); ``geometric`` always uses the latter.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.chat.config import ChatSettings
from services.segmenter.backends import BACKENDS
from services.segmenter.backends.base import SegmenterBackend


class BoxVLMSettings(ChatSettings):
    """The box fallback's VLM (env prefix ``SEGMENTER_VLM_``)."""

    model_config = SettingsConfigDict(env_prefix="SEGMENTER_VLM_", extra="ignore")

    backend: Literal["none", "openai", "qwen3vl"] = "none"
    max_new_tokens: int = Field(256, ge=1)


class SegmenterSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="SEGMENTER_", extra="ignore")

    backend: Literal["oracle", "sam3"] = "oracle"
    model_dir: Path | None = None
    device: str = "cpu"
    score_threshold: float = Field(0.5, ge=0, le=1)
    mask_threshold: float = Field(0.5, ge=0, le=1)
    fallback: bool = True
    parts: Literal["auto", "geometric"] = "auto"

    @property
    def label(self) -> str:
        return (
            f"sam3 ({Path(str(self.model_dir)).name})" if self.backend == "sam3" else "oracle (scene labels)"
        )

    def backend_class(self) -> type:
        mod, _, name = BACKENDS[self.backend].partition(":")
        return getattr(importlib.import_module(mod), name)

    def build(self) -> SegmenterBackend:
        """The backend this server's settings name (imports only its module)."""
        return self.backend_class().from_settings(self)
