"""PNG encoding shared by the stages, the gateway and the client (Pillow, imported when used)."""

from __future__ import annotations

import io

import numpy as np


def png_bytes(image: np.ndarray) -> bytes:
    """(H, W, 3) uint8 colour or (H, W) uint8/uint16 single-channel array → PNG bytes."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG")
    return buf.getvalue()
