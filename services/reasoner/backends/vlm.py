"""The reasoner over a chat VLM (OpenAI-compatible endpoint or local Qwen3-VL): the paper's prompts, every
answer validated and re-asked (:mod:`services.reasoner.questions`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from services.common.chat import ChatBackend
from services.common.images import png_bytes
from services.common.observation import Observation
from services.reasoner import questions
from services.reasoner.parsing import Rejected, Selection


def crop_png(rgb: np.ndarray, mask: np.ndarray, pad: int = 8) -> bytes:
    """PNG of the mask's bounding box (+ ``pad`` pixels) in ``rgb``: the part-listing prompt's image."""
    ys, xs = np.nonzero(mask)
    y0, y1 = max(0, ys.min() - pad), min(rgb.shape[0], ys.max() + pad + 1)
    x0, x1 = max(0, xs.min() - pad), min(rgb.shape[1], xs.max() + pad + 1)
    return png_bytes(rgb[y0:y1, x0:x1])


class VLMReasoner:
    def __init__(self, chat: ChatBackend, label: str, max_reasks: int = 2) -> None:
        self.chat, self.label, self.objects_label, self.max_reasks = chat, label, label, max_reasks

    @classmethod
    def from_settings(cls, cfg) -> VLMReasoner:
        return cls(cfg.build_chat(), cfg.label, cfg.max_reasks)

    def warm(self) -> None:
        """Nothing: the chat backend loaded (or connected) when it was built."""

    def enumerate_objects(self, obs: Observation, seed: int | None = None) -> list[str]:
        return list(dict.fromkeys(questions.enumerate_objects(self.chat, obs.png, self.max_reasks, seed)))

    def list_parts(self, obs: Observation, name: str, seed: int | None = None) -> list[str]:
        crop = crop_png(obs.rgb, obs.mask(name))
        return questions.list_parts(self.chat, crop, name, self.max_reasks, seed)

    def select(
        self,
        obs: Observation,
        instruction: str,
        parts: dict[str, list[str]],
        rejected: Sequence[Rejected] = (),
        task_type: str | None = None,
        seed: int | None = None,
    ) -> Selection:
        return questions.select_tool(
            self.chat, obs.png, instruction, parts, self.max_reasks, rejected, task_type, seed
        )
