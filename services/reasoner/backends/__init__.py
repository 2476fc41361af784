"""Reasoner backends, picked by ``REASONER_BACKEND`` from ``BACKENDS`` (name → ``"module:Class"``; a module is
imported only when picked): ``knowledge`` (offline default) and the VLM backends ``openai`` and ``qwen3vl``
(one class over any chat backend of :mod:`services.common.chat`)."""

from __future__ import annotations

from services.reasoner.backends.base import Reasoner

BACKENDS: dict[str, str] = {
    "knowledge": "services.reasoner.backends.knowledge:KnowledgeReasoner",
    "openai": "services.reasoner.backends.vlm:VLMReasoner",
    "qwen3vl": "services.reasoner.backends.vlm:VLMReasoner",
}

__all__ = ["BACKENDS", "Reasoner"]
