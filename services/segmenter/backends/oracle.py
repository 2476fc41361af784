"""Oracle segmentation for scene-kit scenes: masks read from label images (``instance.png`` / ``parts.png``
of the observation, or the part labels rendered into the grounder's views). Every instance it returns is
exact; results are marked ``oracle`` so they are never mistaken for a model's."""

from __future__ import annotations

import re

import numpy as np

from services.common.camera import Intrinsics
from services.common.errors import InvalidInputError
from services.common.observation import Observation, SceneTruth
from services.segmenter.backends.base import Box, Instance, ViewGroup, per_image


def _key(text: str) -> str:
    return re.sub(r"\s+", " ", text.strip().lower())


class OracleSegmenter:
    """``labels[i]`` is image i's (H, W) integer label map; ``vocabulary`` maps a prompt (an object name, a
    part name, or "object part") to the label ids it denotes. ``broadcast``: one label map for any number of
    copies of the same image."""

    name = "oracle"
    oracle = True

    def __init__(
        self, labels: list[np.ndarray], vocabulary: dict[str, list[int]], broadcast: bool = False
    ) -> None:
        self.labels = [np.asarray(lab) for lab in labels]
        self.vocabulary = {_key(k): list(v) for k, v in vocabulary.items()}
        self.broadcast = broadcast and len(self.labels) == 1

    def segment(
        self,
        images: list[np.ndarray],
        text: str | list[str | None] | None = None,
        boxes: list[list[Box]] | None = None,
    ) -> list[list[Instance]]:
        labels = self.labels * len(images) if self.broadcast else self.labels
        if len(images) != len(labels):
            raise InvalidInputError(
                "images", f"expected {len(labels)} images (one per label map), got {len(images)}"
            )
        prompts = per_image(text, len(images), "text")
        out: list[list[Instance]] = []
        for i, (img, lab, prompt) in enumerate(zip(images, labels, prompts, strict=True)):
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


class OracleBackend:
    """The ``oracle`` segmenter backend: binds an :class:`OracleSegmenter` to a scene-kit scene's truth — its
    instance labels for the observation, its true part labels rendered at the grounder's view poses for the
    views. Uploaded images have no truth, so it refuses them (``serves_images = False``)."""

    name = "oracle"
    label = "oracle (scene labels)"
    serves_images = False

    @classmethod
    def from_settings(cls, cfg) -> OracleBackend:
        return cls()

    @staticmethod
    def _truth(obs: Observation) -> SceneTruth:
        if obs.truth is None:
            raise InvalidInputError("observation", "the oracle segmenter needs a scene-kit scene")
        return obs.truth

    def for_observation(self, obs: Observation) -> OracleSegmenter:
        """Object masks from the scene's instance labels (any number of copies of the observation)."""
        t = self._truth(obs)
        vocab: dict[str, list[int]] = {}
        for o in t.objects:
            vocab.setdefault(o.name, [o.instance_id])
        return OracleSegmenter([t.labels["instance"]], vocab, broadcast=True)

    def for_views(self, obs: Observation, groups: list[ViewGroup]) -> OracleSegmenter:
        """Part masks in rendered views: each group's object's true part labels rendered at its view poses
        (label = part index + 1); the images are the groups' views, concatenated in order."""
        from services.common.render import RaycastRenderer, RenderMesh

        t = self._truth(obs)
        labels: list[np.ndarray] = []
        vocab: dict[str, list[int]] = {}
        rendered: dict[str, np.ndarray] = {}  # by object: two regions of the tool share its views
        for g in groups:
            k = t.index(g.object)
            key = g.object
            if key not in rendered:
                v, f, p = t.mesh(k)
                r = RaycastRenderer([RenderMesh(v, f, 1, None, p + 1)])
                rendered[key] = r.render(Intrinsics(**g.intrinsics), list(np.asarray(g.poses))).part
            labels += list(rendered[key])
            parts = t.objects[k].parts
            vocab[g.object] = list(range(1, len(parts) + 1))
            for i, part in enumerate(parts):
                vocab[f"{g.object} {part}"] = [i + 1]
        return OracleSegmenter(labels, vocab)
