"""Box grounding through a chat VLM: the prompt and the parser of Qwen3-VL's ``bbox_2d`` answers (0–1000
normalised coordinates). Used by the segmenter's box fallback."""

from __future__ import annotations

import json
import re

import numpy as np

from services.common.errors import AnswerError
from services.common.images import png_bytes

GROUNDING_PROMPT = (
    'Locate every "{part}" in the image. Output only JSON: a list of {{"bbox_2d": [x1, y1, x2, y2], '
    '"label": "{part}"}} with coordinates normalised to 0-1000.'
)
_FENCE = re.compile(r"```(?:json)?", re.I)


def parse_boxes(text: str, width: int, height: int) -> list[tuple[float, float, float, float]]:
    """Qwen3-VL grounding answer → pixel boxes. Qwen3-VL answers ``[{"bbox_2d": [x0, y0, x1, y1], "label": …}]``
    in 0–1000 normalised coordinates; boxes are scaled to the image, clipped, and empty ones rejected."""
    body = _FENCE.sub("", text or "")
    start, end = body.find("["), body.rfind("]")
    if start < 0 or end < start:
        raise AnswerError("no JSON list of boxes in the answer")
    try:
        items = json.loads(body[start : end + 1])
    except json.JSONDecodeError as exc:
        raise AnswerError(f"malformed JSON: {exc.msg}") from None
    boxes = []
    for it in items if isinstance(items, list) else []:
        b = it.get("bbox_2d") if isinstance(it, dict) else None
        if not (isinstance(b, list) and len(b) == 4 and all(isinstance(v, int | float) for v in b)):
            continue
        x0, y0, x1, y1 = (min(max(float(v), 0.0), 1000.0) for v in b)
        x0, x1 = sorted((x0 * width / 1000.0, x1 * width / 1000.0))
        y0, y1 = sorted((y0 * height / 1000.0, y1 * height / 1000.0))
        if x1 - x0 >= 1.0 and y1 - y0 >= 1.0:
            boxes.append((x0, y0, x1, y1))
    if not boxes:
        raise AnswerError("no valid bbox_2d in the answer")
    return boxes


def ask_boxes(chat, image: np.ndarray, part: str) -> list[tuple[float, float, float, float]]:
    """Pixel boxes (x0, y0, x1, y1) of ``part`` in ``image`` (H, W, 3) uint8, asked of any chat backend
    that answers Qwen3-VL's grounding format; raises AnswerError on an unusable answer."""
    text = chat.chat(
        "You are a visual grounding assistant.", GROUNDING_PROMPT.format(part=part), [png_bytes(image)]
    )
    h, w = np.asarray(image).shape[:2]
    return parse_boxes(text, w, h)
