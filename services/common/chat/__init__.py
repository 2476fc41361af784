"""Chat (VLM) backends shared by the services that talk to a VLM: the reasoner (names, parts, selection)
and the segmenter's box fallback. Each worker builds only the backend its own settings name
(``REASONER_*`` or ``SEGMENTER_VLM_*``, see :mod:`services.common.chat.config`).

``BACKENDS`` maps a backend name to ``"module:Class"``; a backend is imported only when picked, so nothing
here imports torch or httpx at import time.
"""

from __future__ import annotations

from services.common.chat.base import BackendError, ChatBackend

BACKENDS: dict[str, str] = {
    "openai": "services.common.chat.openai_compat:OpenAICompatible",
    "qwen3vl": "services.common.chat.qwen3vl:Qwen3VL",
}

__all__ = ["BACKENDS", "BackendError", "ChatBackend"]
