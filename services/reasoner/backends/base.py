"""The chat-backend Protocol every VLM backend implements."""

from __future__ import annotations

from typing import Protocol

from services.common.errors import Grow2Error


class BackendError(Grow2Error, RuntimeError):
    """The model endpoint failed (after retries for transient errors); the message says how."""


class ChatBackend(Protocol):
    """``chat(system, user, images) → the assistant's text``; images are PNG/JPEG bytes, sent before the text."""

    name: str
    model: str

    def chat(self, system: str, user: str, images: list[bytes] | None = None) -> str: ...
