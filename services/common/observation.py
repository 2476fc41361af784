"""The observation every stage works on, and the scene kit's truth that oracle backends are built from.

The observation is either in the request (uploaded images, stored as artifacts by the gateway) or the output
of the ``observe`` stage (scene-kit scenes). Its ``arrays`` artifact holds ``rgb`` (H, W, 3) uint8 and
``depth`` (H, W) float32 metres (0/NaN missing); ``rgb_png`` the PNG bytes for VLMs. Arrays load on first
use, so a stage that needs only the PNG (a VLM call) does not read the depth.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from services.common.artifacts import ArtifactStore
from services.common.camera import Intrinsics
from services.common.stage_io import (
    ObservationRecord,
    ObserveOut,
    SceneTruthRecord,
    SegmentObjectsOut,
    State,
    TruthObject,
)


@dataclass
class SceneTruth:
    """The scene kit's ground truth (``observe`` output): label images and true meshes in the camera frame.
    Only oracle backends read it; uploaded images have none."""

    record: SceneTruthRecord
    artifacts: ArtifactStore

    @property
    def objects(self) -> list[TruthObject]:
        return self.record.objects

    @cached_property
    def labels(self) -> dict[str, np.ndarray]:
        """``instance`` and ``part`` (H, W) int32 label images of the observation."""
        return self.artifacts.get_arrays(self.record.labels)

    @cached_property
    def _meshes(self) -> dict[str, np.ndarray]:
        return self.artifacts.get_arrays(self.record.meshes)

    def index(self, name: str) -> int:
        """Index of the object called ``name`` (KeyError if none)."""
        for k, o in enumerate(self.objects):
            if o.name == name:
                return k
        raise KeyError(name)

    def mesh(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Object ``k``'s true mesh: vertices (V, 3) camera frame m, faces (F, 3), face part index (F,)."""
        m = self._meshes
        return m[f"v{k}"], m[f"f{k}"], m[f"p{k}"]


@dataclass
class Observation:
    """RGB-D + intrinsics (+ camera pose in the world frame) of one request, the scene's truth when it is a
    scene-kit scene, and — once ``segment_objects`` has run — one mask per candidate object."""

    record: ObservationRecord
    artifacts: ArtifactStore
    truth: SceneTruth | None = None
    objects: SegmentObjectsOut | None = None
    _masks: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    @cached_property
    def _arrays(self) -> dict[str, np.ndarray]:
        return self.artifacts.get_arrays(self.record.arrays)

    @property
    def rgb(self) -> np.ndarray:
        """(H, W, 3) uint8."""
        return self._arrays["rgb"]

    @property
    def depth(self) -> np.ndarray:
        """(H, W) float32 metres, 0/NaN missing."""
        return self._arrays["depth"]

    @cached_property
    def png(self) -> bytes:
        """The RGB image as PNG bytes (what VLMs are sent)."""
        return self.artifacts.get(self.record.rgb_png)[0]

    @cached_property
    def intrinsics(self) -> Intrinsics:
        return Intrinsics(**self.record.intrinsics)

    @cached_property
    def T_world_camera(self) -> np.ndarray | None:
        T = self.record.T_world_camera
        return None if T is None else np.asarray(T, dtype=np.float64)

    @property
    def shape(self) -> tuple[int, int]:
        return self.intrinsics.height, self.intrinsics.width

    @cached_property
    def points(self) -> np.ndarray:
        """(H, W, 3) camera-frame point map, metres, NaN where depth is missing."""
        from services.common.geometry import point_map

        return point_map(self.depth, self.intrinsics)

    @cached_property
    def normals(self) -> np.ndarray:
        """(H, W, 3) unit normals of the point map facing the camera (NaN where undefined)."""
        from services.common.geometry import point_normals

        return point_normals(self.points)

    @cached_property
    def masks(self) -> np.ndarray:
        """(N, H, W) bool masks of the segmented objects, in ``objects.order``."""
        if self.objects is None:
            raise RuntimeError("the objects have not been segmented yet")
        return self.artifacts.get_arrays(self.objects.masks)["masks"]

    def mask(self, name: str) -> np.ndarray:
        """(H, W) bool mask of the object called ``name``."""
        if self.objects is None:
            raise RuntimeError("the objects have not been segmented yet")
        return self.masks[self.objects.order.index(name)]


def observation_record(state: State) -> ObservationRecord:
    """The observation's wire record (artifact ids, intrinsics, pose) from the request or ``observe``."""
    if state.request.get("observation"):
        return ObservationRecord.model_validate(state.request["observation"])
    return ObserveOut.of(state).observation


def scene_truth(artifacts: ArtifactStore, state: State) -> SceneTruth | None:
    """The scene kit's truth for oracle backends (None for uploaded images)."""
    if state.request.get("observation") or not state.has(ObserveOut.stage):
        return None
    return SceneTruth(ObserveOut.of(state).truth, artifacts)


def load_observation(artifacts: ArtifactStore, state: State) -> Observation:
    """The request's observation, with the scene's truth and the object masks when they exist."""
    return Observation(
        observation_record(state),
        artifacts,
        scene_truth(artifacts, state),
        SegmentObjectsOut.maybe(state),
    )


def rle_encode(mask: np.ndarray) -> dict:
    """Row-major run lengths of a (H, W) bool mask, starting with a run of False: {"size": [H, W], "counts"}."""
    flat = np.asarray(mask, bool).ravel()
    change = np.flatnonzero(np.diff(flat.astype(np.int8))) + 1
    bounds = np.concatenate([[0], change, [flat.size]])
    counts = np.diff(bounds).tolist()
    if flat.size and flat[0]:
        counts = [0, *counts]
    return {"size": list(mask.shape), "counts": counts}


def rle_decode(rle: dict) -> np.ndarray:
    """Inverse of :func:`rle_encode`."""
    h, w = rle["size"]
    vals = np.zeros(len(rle["counts"]), bool)
    vals[1::2] = True
    flat = np.repeat(vals, rle["counts"])
    if flat.size != h * w:
        raise ValueError(f"RLE counts sum to {flat.size}, expected {h * w}")
    return flat.reshape(h, w)
