"""Reasoner settings (env prefix ``REASONER_``) and the backend they pick.

``backend``: ``knowledge`` (offline default; lists parts and selects, but cannot name objects in an
arbitrary image, so it serves scene-kit requests only), ``openai`` (any OpenAI-compatible endpoint: vLLM,
SGLang, GPT-5.2; ``url``, ``model``, key from the env var named by ``api_key_env``) or ``qwen3vl`` (local
transformers model from ``model_dir``; also answers the segmenter's box fallback).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.errors import InvalidInputError


class ReasonerSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="REASONER_", extra="ignore")

    backend: Literal["knowledge", "openai", "qwen3vl"] = "knowledge"
    url: str | None = None
    model: str | None = None
    api_key_env: str = "OPENAI_API_KEY"
    cache_dir: Path | None = None
    timeout: float = 60.0
    model_dir: Path | None = None
    device: str = "cpu"
    max_new_tokens: int = 512
    max_reasks: int = 2

    @property
    def is_vlm(self) -> bool:
        return self.backend != "knowledge"

    @property
    def label(self) -> str:
        """Backend and model id, as results report them."""
        if self.backend == "openai":
            return f"openai ({self.model})"
        if self.backend == "qwen3vl":
            return f"qwen3vl ({Path(str(self.model_dir)).name})"
        return "knowledge"

    def build(self):
        """The chat backend (None for ``knowledge``); imports only the chosen module."""
        if self.backend == "openai":
            if not self.url or not self.model:
                raise InvalidInputError(
                    "REASONER_URL", "the openai backend needs REASONER_URL and REASONER_MODEL"
                )
            from services.reasoner.backends.openai_compat import OpenAICompatible

            return OpenAICompatible(
                self.url, self.model, self.api_key_env, timeout=self.timeout, cache_dir=self.cache_dir
            )
        if self.backend == "qwen3vl":
            if self.model_dir is None:
                raise InvalidInputError(
                    "REASONER_MODEL_DIR", "the qwen3vl backend needs a local model folder"
                )
            from services.reasoner.backends.qwen3vl import Qwen3VL

            return Qwen3VL(self.model_dir, self.device, self.max_new_tokens)
        return None
