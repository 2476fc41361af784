"""Decoding and checking uploaded images (numpy + Pillow only). Every error names the field."""

from __future__ import annotations

import base64
import binascii
import io

import numpy as np
from PIL import Image, UnidentifiedImageError

from services.common.camera import Intrinsics, validate_pose
from services.common.errors import InvalidInputError

Image.MAX_IMAGE_PIXELS = None  # the pixel limit is ours (max_pixels), checked before decoding


def b64(field: str, text: str) -> bytes:
    try:
        return base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError):
        raise InvalidInputError(field, "is not valid base64") from None


def _open(field: str, data: bytes, max_pixels: int) -> Image.Image:
    try:
        im = Image.open(io.BytesIO(data))
    except (UnidentifiedImageError, OSError, ValueError):
        raise InvalidInputError(field, "is not a PNG or JPEG image") from None
    if im.format not in ("PNG", "JPEG"):
        raise InvalidInputError(field, f"must be PNG or JPEG, got {im.format}")
    if im.width * im.height > max_pixels:
        raise InvalidInputError(field, f"{im.width}×{im.height} exceeds the limit of {max_pixels} pixels")
    return im


def decode_rgb(data: bytes, max_pixels: int) -> np.ndarray:
    """PNG/JPEG bytes → (H, W, 3) uint8."""
    im = _open("rgb", data, max_pixels)
    try:
        return np.asarray(im.convert("RGB"))
    except OSError:
        raise InvalidInputError("rgb", "image data is truncated or corrupt") from None


MAX_MEDIAN_DEPTH = 20.0  # m: a tabletop scene further than this is a unit mistake (mm sent as metres)


def decode_depth(data: bytes, max_pixels: int) -> np.ndarray:
    """16-bit PNG (mm) or ``.npy`` (m) → (H, W) float32 metres, 0 where missing. Refused when the median
    valid depth exceeds ``MAX_MEDIAN_DEPTH`` (millimetres sent as metres)."""
    if data[:6] == b"\x93NUMPY":
        _check_npy_header(data, max_pixels)
        try:
            d = np.load(io.BytesIO(data), allow_pickle=False)
        except (ValueError, OSError, EOFError):
            raise InvalidInputError("depth", "is not a readable .npy array") from None
        if d.ndim != 2:
            raise InvalidInputError("depth", f"must be a 2-D array, got shape {d.shape}")
        if d.size > max_pixels:
            raise InvalidInputError("depth", f"{d.size} pixels exceed the limit of {max_pixels}")
        if not (np.issubdtype(d.dtype, np.floating) or d.dtype == np.uint16):
            raise InvalidInputError("depth", f".npy depth must be float metres or uint16 mm, got {d.dtype}")
        m = d.astype(np.float64) / 1000.0 if d.dtype == np.uint16 else d.astype(np.float64)
    else:
        im = _open("depth", data, max_pixels)
        if im.mode not in ("I;16", "I;16B", "I"):
            raise InvalidInputError("depth", f"PNG depth must be 16-bit (millimetres), got mode {im.mode}")
        try:
            m = np.asarray(im, dtype=np.float64) / 1000.0
        except OSError:
            raise InvalidInputError("depth", "image data is truncated or corrupt") from None
    if (m[np.isfinite(m)] < 0).any():
        raise InvalidInputError("depth", "has negative values")
    if np.isinf(m).any():
        raise InvalidInputError("depth", "has infinite values")
    m = np.where(np.isfinite(m), m, 0.0)
    if not (m > 0).any():
        raise InvalidInputError("depth", "has no valid pixel (all 0 or NaN)")
    median = float(np.median(m[m > 0]))
    if median > MAX_MEDIAN_DEPTH:
        unit = "millimetres (float .npy depth must be metres: divide by 1000, or send uint16 mm)"
        raise InvalidInputError(
            "depth",
            f"median depth {median:.1f} m is beyond {MAX_MEDIAN_DEPTH:.0f} m: it looks like "
            + (unit if data[:6] == b"\x93NUMPY" and median > 100 else "a scene too far for a tabletop robot"),
        )
    return m.astype(np.float32)


def _check_npy_header(data: bytes, max_pixels: int) -> None:
    """Shape and dtype from the ``.npy`` header, checked before any array is allocated."""
    f = io.BytesIO(data)
    try:
        version = np.lib.format.read_magic(f)
        read = (
            np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        )
        shape, _, dtype = read(f)
    except (ValueError, OSError, EOFError, SyntaxError):
        raise InvalidInputError("depth", "is not a readable .npy array") from None
    if len(shape) != 2:
        raise InvalidInputError("depth", f"must be a 2-D array, got shape {shape}")
    if int(np.prod(shape, dtype=np.float64)) > max_pixels:
        raise InvalidInputError("depth", f"{shape[0]}×{shape[1]} exceeds the limit of {max_pixels} pixels")
    if dtype.hasobject:
        raise InvalidInputError("depth", ".npy depth must be float metres or uint16 mm, got objects")
    need = int(np.prod(shape)) * dtype.itemsize
    if len(data) - f.tell() < need:
        raise InvalidInputError("depth", f".npy data is truncated ({len(data) - f.tell()} of {need} bytes)")


def decode_mask(field: str, mask, shape: tuple[int, int], max_pixels: int) -> np.ndarray:
    """An object's mask (base64 PNG, non-zero = object, or run lengths ``{"size", "counts"}``) → (H, W) bool
    of the colour image's ``shape``."""
    h, w = shape
    if isinstance(mask, str):
        im = _open(field, b64(field, mask), max_pixels)
        try:
            arr = np.asarray(im)
        except OSError:
            raise InvalidInputError(field, "image data is truncated or corrupt") from None
        arr = arr.reshape(arr.shape[0], arr.shape[1], -1)
        if im.mode in ("LA", "RGBA", "PA"):
            arr = arr[..., :-1]  # the colour channels: transparency is not the mask
        m = arr.any(axis=-1)
    else:
        size = [int(x) for x in mask["size"]]
        counts = np.asarray(mask["counts"], dtype=np.int64)
        if (counts < 0).any():
            raise InvalidInputError(field, "run lengths must be ≥ 0")
        if size != [h, w]:
            raise InvalidInputError(field, f"size {size} differs from the image's [{h}, {w}]")
        if int(counts.sum()) != h * w:
            raise InvalidInputError(
                field, f"run lengths sum to {int(counts.sum())}, the image has {h * w} pixels"
            )
        vals = np.zeros(len(counts), bool)
        vals[1::2] = True
        m = np.repeat(vals, counts).reshape(h, w)
    if m.shape != (h, w):
        raise InvalidInputError(field, f"is {m.shape[1]}×{m.shape[0]}, the image is {w}×{h}")
    if not m.any():
        raise InvalidInputError(field, "is empty (no object pixel)")
    return m


def check_objects(objects: list, rgb: np.ndarray, depth: np.ndarray, max_pixels: int) -> np.ndarray:
    """The request's objects' masks (N, H, W) bool; each must cover observed depth."""
    masks = []
    for i, o in enumerate(objects):
        field = f"objects[{i}].mask"
        m = decode_mask(
            field, o.mask if isinstance(o.mask, str) else o.mask.model_dump(), rgb.shape[:2], max_pixels
        )
        seen = int((m & (depth > 0)).sum())
        if seen < 20:
            raise InvalidInputError(
                field, f"{o.name!r} covers {seen} pixels with depth (at least 20 are needed to see it in 3-D)"
            )
        masks.append(m)
    return np.stack(masks)


def check_observation(
    rgb: np.ndarray, depth: np.ndarray, intrinsics: Intrinsics, pose: list | None
) -> np.ndarray | None:
    """Shapes agree with each other and with the intrinsics; the pose is rigid. Returns the pose (4, 4)."""
    if depth.shape != rgb.shape[:2]:
        raise InvalidInputError(
            "depth", f"is {depth.shape[1]}×{depth.shape[0]}, rgb is {rgb.shape[1]}×{rgb.shape[0]}"
        )
    if (intrinsics.width, intrinsics.height) != (rgb.shape[1], rgb.shape[0]):
        raise InvalidInputError(
            "intrinsics",
            f"say {intrinsics.width}×{intrinsics.height}, the images are {rgb.shape[1]}×{rgb.shape[0]}",
        )
    return None if pose is None else validate_pose(pose, "T_world_camera")
