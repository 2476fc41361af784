"""The observation every stage works on: RGB, depth, intrinsics and (optionally) the camera pose.

It is either in the request (uploaded images, stored as artifacts by the gateway) or the output of the
``observe`` stage (scene-kit scenes). ``arrays`` is an ``.npz`` artifact with ``rgb`` (H, W, 3) uint8 and
``depth`` (H, W) float32 metres (0/NaN missing); ``rgb_png`` the PNG bytes for VLMs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.common.artifacts import ArtifactStore
from services.common.camera import Intrinsics


@dataclass
class Observation:
    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    T_world_camera: np.ndarray | None
    rgb_png: str

    @property
    def shape(self) -> tuple[int, int]:
        return self.rgb.shape[:2]


def observation_record(state) -> dict:
    """The observation's wire record (artifact ids, intrinsics, pose) from the request or ``observe``."""
    if state.request.get("observation"):
        return state.request["observation"]
    return state.out("observe")["observation"]


def load_observation(artifacts: ArtifactStore, state) -> Observation:
    rec = observation_record(state)
    a = artifacts.get_arrays(rec["arrays"])
    T = rec.get("T_world_camera")
    return Observation(
        a["rgb"],
        a["depth"],
        Intrinsics(**rec["intrinsics"]),
        None if T is None else np.asarray(T, dtype=np.float64),
        rec["rgb_png"],
    )


def truth(state) -> dict | None:
    """The scene kit's ground truth for oracle backends (None for uploaded images)."""
    if state.request.get("observation"):
        return None
    return state.out("observe").get("truth")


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
