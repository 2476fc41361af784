"""The chat-backend Protocol every VLM backend implements."""

from __future__ import annotations

from typing import Protocol

from services.common.errors import BackendError

__all__ = ["BackendError", "ChatBackend"]


class ChatBackend(Protocol):
    """``chat(system, user, images, seed) → the assistant's text``; images are PNG/JPEG bytes, sent before
    the text. ``temperature`` 0 decodes greedily (``seed`` is then ignored); above 0 the answer is sampled,
    and ``seed`` (the request's ``options.seed``: a benchmark trial's) picks the sample, so trials differ
    as the paper's do and a repeat of the same seed gives the same answer."""

    name: str
    model: str
    temperature: float

    def chat(
        self, system: str, user: str, images: list[bytes] | None = None, seed: int | None = None
    ) -> str: ...
