"""Reasoner settings (env prefix ``REASONER_``) and the backend they pick.

``backend``: ``knowledge`` (offline default; lists parts and selects, but cannot name objects in an
arbitrary image, so it serves scene-kit requests only), ``openai`` (any OpenAI-compatible endpoint: vLLM,
SGLang, GPT-5.2; ``url``, ``model``, key from the env var named by ``api_key_env``) or ``qwen3vl`` (local
transformers model from ``model_dir``). The segmenter's box fallback has its own VLM settings
(``SEGMENTER_VLM_*``), so a reasoner worker never loads the segmenter's model and vice versa.
"""

from __future__ import annotations

import importlib
from typing import Literal

from pydantic import Field
from pydantic_settings import SettingsConfigDict

from services.common.chat.config import ChatSettings
from services.reasoner.backends import BACKENDS, Reasoner


class ReasonerSettings(ChatSettings):
    model_config = SettingsConfigDict(env_prefix="REASONER_", extra="ignore")

    backend: Literal["knowledge", "openai", "qwen3vl"] = "knowledge"
    max_reasks: int = Field(2, ge=0, le=10)

    @property
    def label(self) -> str:
        """Backend and model id, as results report them."""
        return self.chat_label or self.backend

    def build(self) -> Reasoner:
        """The reasoner backend this server's settings name (imports only its module)."""
        mod, _, name = BACKENDS[self.backend].partition(":")
        return getattr(importlib.import_module(mod), name).from_settings(self)
