"""The chat-backend Protocol every VLM backend implements."""

from __future__ import annotations

from typing import Protocol

from services.common.errors import BackendError

__all__ = ["BackendError", "ChatBackend"]


class ChatBackend(Protocol):
    """``chat(system, user, images) → the assistant's text``; images are PNG/JPEG bytes, sent before the text."""

    name: str
    model: str

    def chat(self, system: str, user: str, images: list[bytes] | None = None) -> str: ...
