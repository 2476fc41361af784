"""Local Qwen3-VL (transformers ``Qwen3VLForConditionalGeneration`` + its processor) from a local folder:
the same prompts as the OpenAI-compatible backend, and the bounding-box grounding prompt used by the
segmenter's fallback (Qwen3-VL answers boxes in 0–1000 normalised coordinates)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from services.common.chat.boxes import ask_boxes
from services.common.errors import InvalidInputError


class Qwen3VL:
    name = "qwen3vl"

    def __init__(
        self, model_dir: str | Path, device: str = "cpu", max_new_tokens: int = 512, temperature: float = 0.0
    ) -> None:
        path = Path(model_dir)
        if not (path / "config.json").is_file():
            raise InvalidInputError(
                "model_dir", f"{path} is not a local Qwen3-VL model folder (no config.json)"
            )
        try:
            import torch
            from transformers import AutoProcessor, Qwen3VLForConditionalGeneration
        except ImportError as exc:  # pragma: no cover
            raise ImportError("Qwen3-VL needs torch and transformers: pip install 'grow2[reasoner]'") from exc
        self._torch = torch
        self.model = (
            Qwen3VLForConditionalGeneration.from_pretrained(str(path), local_files_only=True)
            .to(device)
            .eval()
        )
        self.processor = AutoProcessor.from_pretrained(str(path), local_files_only=True)
        self.model_name = path.name
        self.device, self.max_new_tokens = device, int(max_new_tokens)
        self.temperature = float(temperature)

    @property
    def model_id(self) -> str:
        return self.model_name

    def chat(self, system: str, user: str, images: list[bytes] | None = None, seed: int | None = None) -> str:
        """The assistant's text: greedy at ``temperature`` 0, else sampled with torch seeded by ``seed``
        (0 when None) just before generating, so one seed gives one answer."""
        from PIL import Image

        pics = [Image.open(io.BytesIO(b)).convert("RGB") for b in (images or [])]
        content = [{"type": "image", "image": p} for p in pics] + [{"type": "text", "text": user}]
        messages = [
            {"role": "system", "content": [{"type": "text", "text": system}]},
            {"role": "user", "content": content},
        ]
        inputs = self.processor.apply_chat_template(
            messages, tokenize=True, add_generation_prompt=True, return_dict=True, return_tensors="pt"
        ).to(self.device)
        sampling: dict = {"do_sample": False}
        if self.temperature > 0:
            sampling = {"do_sample": True, "temperature": self.temperature}
            self._torch.manual_seed(int(seed or 0))
        with self._torch.inference_mode():
            out = self.model.generate(**inputs, max_new_tokens=self.max_new_tokens, **sampling)
        new = out[:, inputs["input_ids"].shape[1] :]
        return self.processor.batch_decode(new, skip_special_tokens=True)[0]

    def ask_boxes(self, image: np.ndarray, part: str) -> list[tuple[float, float, float, float]]:
        """Pixel boxes of ``part`` in ``image`` (H, W, 3) uint8; raises AnswerError on an unusable answer."""
        return ask_boxes(self, image, part)
