"""Oracle segmentation for scene-kit scenes: masks read from label images (``instance.png`` / ``parts.png``
of the observation, or the part labels rendered into the grounder's views). Every instance it returns is
exact; results are marked ``oracle`` so they are never mistaken for a model's."""

from __future__ import annotations

import re

import numpy as np

from services.common.errors import InvalidInputError
from services.segmenter.backends.base import Box, Instance, per_image


def _key(text: str) -> str:
    return re.sub(r"\s+", " ", text.strip().lower())


class OracleSegmenter:
    """``labels[i]`` is image i's (H, W) integer label map; ``vocabulary`` maps a prompt (an object name, a
    part name, or "object part") to the label ids it denotes."""

    name = "oracle"
    oracle = True

    def __init__(self, labels: list[np.ndarray], vocabulary: dict[str, list[int]]) -> None:
        self.labels = [np.asarray(lab) for lab in labels]
        self.vocabulary = {_key(k): list(v) for k, v in vocabulary.items()}

    def segment(
        self,
        images: list[np.ndarray],
        text: str | list[str | None] | None = None,
        boxes: list[list[Box]] | None = None,
    ) -> list[list[Instance]]:
        if len(images) != len(self.labels):
            raise InvalidInputError(
                "images", f"expected {len(self.labels)} images (one per label map), got {len(images)}"
            )
        prompts = per_image(text, len(images), "text")
        out: list[list[Instance]] = []
        for i, (img, lab, prompt) in enumerate(zip(images, self.labels, prompts, strict=True)):
            if np.asarray(img).shape[:2] != lab.shape:
                raise InvalidInputError(
                    "images", f"image {i} is {np.asarray(img).shape[:2]}, labels are {lab.shape}"
                )
            ids = (
                self.vocabulary.get(_key(prompt), [])
                if prompt
                else sorted(set(np.unique(lab).tolist()) - {0})
            )
            found = []
            for lid in ids:
                m = lab == lid
                if boxes is not None and boxes[i]:
                    keep = np.zeros_like(m)
                    for x0, y0, x1, y1 in boxes[i]:
                        keep[int(y0) : int(np.ceil(y1)), int(x0) : int(np.ceil(x1))] = True
                    m &= keep
                if m.any():
                    found.append(Instance.from_mask(m, 1.0, prompt or str(lid)))
            out.append(found)
        return out

    @classmethod
    def for_scene(
        cls, record: dict, instance: np.ndarray, parts: np.ndarray
    ) -> tuple[OracleSegmenter, OracleSegmenter]:
        """Object and part segmenters for a scene folder's observation (``scene.json`` record and images)."""
        objects = {o["name"]: [o["instance_id"]] for o in record["objects"]}
        part_vocab: dict[str, list[int]] = {}
        for o in record["objects"]:
            for p in o["parts"]:
                part_vocab.setdefault(f"{o['name']} {p['name']}", []).append(p["part_id"])
        return cls([instance], objects), cls([parts], part_vocab)
