"""Settings of one chat backend (pydantic-settings). Each service that needs a VLM subclasses
:class:`ChatSettings` with its own env prefix, so a worker builds exactly the model its settings name:
``REASONER_*`` for the reasoner, ``SEGMENTER_VLM_*`` for the segmenter's box fallback.

``backend``: ``openai`` (any OpenAI-compatible endpoint: vLLM, SGLang, GPT-5.2; ``url``, ``model``, key from
the env var named by ``api_key_env``), ``qwen3vl`` (local transformers model from ``model_dir``) or a
service's own non-VLM choice (``none``, or the reasoner's ``knowledge``), for which :meth:`build_chat`
returns None.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from pydantic import Field
from pydantic_settings import BaseSettings

from services.common.chat import BACKENDS
from services.common.errors import InvalidInputError


class ChatSettings(BaseSettings):
    """Fields shared by every chat backend; ``_prefix`` is the env prefix (for messages)."""

    backend: str = "none"
    url: str | None = None
    model: str | None = None
    api_key_env: str = "OPENAI_API_KEY"
    cache_dir: Path | None = None
    timeout: float = Field(60.0, gt=0)
    model_dir: Path | None = None
    device: str = "cpu"
    max_new_tokens: int = Field(512, ge=1)
    # 0: greedy, every trial the same answer. Above 0 (the paper's VLM trials): sampled, the request's
    # options.seed picks the sample (sent as the OpenAI ``seed``; torch's seed for a local model).
    temperature: float = Field(0.0, ge=0.0, le=2.0)

    @property
    def _prefix(self) -> str:
        return str(self.model_config.get("env_prefix", ""))

    @property
    def is_vlm(self) -> bool:
        return self.backend in BACKENDS

    @property
    def chat_label(self) -> str | None:
        """Backend and model id, as results report them (None when no VLM is configured)."""
        if self.backend == "openai":
            return f"openai ({self.model})"
        if self.backend == "qwen3vl":
            return f"qwen3vl ({Path(str(self.model_dir)).name})"
        return None

    def build_chat(self) -> Any:
        """The configured chat backend (None when it is not a VLM); imports only the chosen module."""
        if not self.is_vlm:
            return None
        p = self._prefix
        if self.backend == "openai" and (not self.url or not self.model):
            raise InvalidInputError(f"{p}URL", f"the openai backend needs {p}URL and {p}MODEL")
        if self.backend == "qwen3vl" and self.model_dir is None:
            raise InvalidInputError(f"{p}MODEL_DIR", "the qwen3vl backend needs a local model folder")
        mod, _, name = BACKENDS[self.backend].partition(":")
        cls = getattr(importlib.import_module(mod), name)
        if self.backend == "openai":
            return cls(
                self.url,
                self.model,
                self.api_key_env,
                timeout=self.timeout,
                cache_dir=self.cache_dir,
                temperature=self.temperature,
            )
        return cls(self.model_dir, self.device, self.max_new_tokens, self.temperature)
