"""SAM3 through transformers (``Sam3Model`` + ``Sam3Processor``), loaded with ``from_pretrained`` from a
local folder — never from a hub at run time. Text prompts, box prompts and text + box; thresholds
configurable; masks come back at each input image's resolution. Needs ``torch==2.14.1`` and
``torchvision==0.29.1`` (box prompts use torchvision's ``roi_align``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.common.errors import InvalidInputError
from services.segmenter.backends.base import Box, Instance, per_image

BOX_ONLY_TEXT = "visual"  # SAM3's prompt text when only boxes are given


class Sam3Segmenter:
    """A :class:`SegmenterBackend` and a :class:`Segmenter` at once: the same model for every image."""

    name = "sam3"
    serves_images = True

    @classmethod
    def from_settings(cls, cfg) -> Sam3Segmenter:
        if cfg.model_dir is None:
            raise InvalidInputError("SEGMENTER_MODEL_DIR", "the sam3 backend needs a local model folder")
        seg = cls(cfg.model_dir, cfg.device, cfg.score_threshold, cfg.mask_threshold)
        seg.label = cfg.label
        return seg

    def for_observation(self, obs) -> Sam3Segmenter:
        return self

    def for_views(self, obs, groups) -> Sam3Segmenter:
        return self

    def __init__(
        self,
        model_dir: str | Path,
        device: str = "cpu",
        score_threshold: float = 0.5,
        mask_threshold: float = 0.5,
    ) -> None:
        path = Path(model_dir)
        if not (path / "config.json").is_file():
            raise InvalidInputError("model_dir", f"{path} is not a local SAM3 model folder (no config.json)")
        try:
            import torch
            from transformers import AutoProcessor, Sam3Model
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError("SAM3 needs torch and transformers: pip install 'grow2[segmenter]'") from exc
        self._torch = torch
        self.model = Sam3Model.from_pretrained(str(path), local_files_only=True).to(device).eval()
        self.processor = AutoProcessor.from_pretrained(str(path), local_files_only=True)
        self.device = device
        self.label = f"sam3 ({path.name})"
        self.score_threshold, self.mask_threshold = float(score_threshold), float(mask_threshold)

    def segment(
        self,
        images: list[np.ndarray],
        text: str | list[str | None] | None = None,
        boxes: list[list[Box]] | None = None,
    ) -> list[list[Instance]]:
        """One batched forward pass for all ``images`` (N of (H, W, 3) uint8)."""
        from PIL import Image

        if not images:
            return []
        pil = []
        for i, im in enumerate(images):
            a = np.asarray(im)
            if a.ndim != 3 or a.shape[2] != 3 or a.dtype != np.uint8:
                raise InvalidInputError(
                    "images", f"image {i} must be (H, W, 3) uint8, got {a.shape} {a.dtype}"
                )
            pil.append(Image.fromarray(a))
        texts = per_image(text, len(pil), "text")
        kw: dict = {"images": pil, "return_tensors": "pt"}
        if boxes is not None:
            if len(boxes) != len(pil) or any(not b for b in boxes):
                raise InvalidInputError("boxes", "give at least one box for every image, or none")
            kw["input_boxes"] = [[list(map(float, b)) for b in bs] for bs in boxes]
            kw["input_boxes_labels"] = [[1] * len(bs) for bs in boxes]
            kw["text"] = [t or BOX_ONLY_TEXT for t in texts]
        else:
            if any(t is None for t in texts):
                raise InvalidInputError("text", "a text prompt is needed when no boxes are given")
            kw["text"] = texts
        inputs = self.processor(**kw).to(self.device)
        with self._torch.inference_mode():
            out = self.model(**inputs)
        sizes = inputs["original_sizes"].tolist()
        results = self.processor.post_process_instance_segmentation(
            out, threshold=self.score_threshold, mask_threshold=self.mask_threshold, target_sizes=sizes
        )
        instances: list[list[Instance]] = []
        for (h, w), res, label in zip(sizes, results, texts, strict=True):
            found = []
            for m, b, s in zip(res["masks"], res["boxes"], res["scores"], strict=True):
                mask = m.cpu().numpy().astype(bool)
                if mask.shape != (h, w):
                    raise InvalidInputError(
                        "sam3 output", f"mask {mask.shape} is not at the input size {(h, w)}"
                    )
                score = float(s)
                if not 0.0 <= score <= 1.0:
                    raise InvalidInputError("sam3 output", f"score {score} outside [0, 1]")
                found.append(Instance(mask, tuple(float(v) for v in b.tolist()), score, label or ""))
            instances.append(found)
        return instances
