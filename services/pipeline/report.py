"""Figures of a grounding result: the overlay PNG (the 3D page is ``services/pipeline/viewer.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from services.common.camera import project

COLORS = {"tool_grasp": (40, 200, 80), "tool_function": (230, 60, 50), "target_function": (50, 120, 240)}


def plan_verdict(result_plan: dict | None, requested: bool = True) -> str:
    """``ok``, ``failed (reason)`` or ``not requested``: a plan that was asked for is never ``none`` (the
    CLI, the viewer and the Rerun summary say it the same way)."""
    if result_plan is None:
        return "not requested" if not requested else "failed (none was made: see the result's warnings)"
    if result_plan.get("success"):
        return "ok"
    return f"failed ({result_plan.get('failure') or 'no reason given'})"


def visible(points: np.ndarray, depth: np.ndarray, K, tolerance: float = 0.01) -> np.ndarray:
    """Pixel coordinates (M, 2) int of the camera-frame ``points`` (N, 3) that the camera sees: inside the
    image and not behind the observed ``depth`` (H, W) m by more than ``tolerance`` (pixels without depth
    count as seen)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[p[:, 2] > 1e-6]
    if len(p) == 0:
        return np.zeros((0, 2), int)
    uv = np.floor(project(K, p)).astype(int)
    H, W = depth.shape
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
    uv, p = uv[inside], p[inside]
    d = depth[uv[:, 1], uv[:, 0]]
    return uv[(d <= 0) | (p[:, 2] <= d + tolerance)]


def overlay_png(result: dict, path: Path) -> None:
    """RGB with the selected tool (orange) and target (cyan) masks and the three regions' visible points (a
    pixel two regions share is drawn in stripes of both colours, so coinciding grasp and function parts stay
    distinguishable), with a legend."""
    a = result["_arrays"]
    img = a["rgb"].astype(np.float64)
    masks = {"tool": (a["tool_id"], (255, 160, 0)), "target": (a["target_id"], (0, 220, 220))}
    for oid, col in masks.values():
        m = a["masks"].get(oid)
        if m is not None:
            img[m] = 0.55 * img[m] + 0.45 * np.array(col)
    H, W = img.shape[:2]
    hits = np.zeros((len(COLORS), H, W), bool)
    keys = list(COLORS)
    for key, region in a["regions"].items():
        uv = visible(region.points, a["depth"], a["K"])
        hits[keys.index(key), uv[:, 1], uv[:, 0]] = True
    n = hits.sum(axis=0)
    vv, uu = np.nonzero(n)
    for v, u in zip(vv, uu, strict=True):
        which = np.flatnonzero(hits[:, v, u])
        img[v, u] = COLORS[keys[which[((u + v) // 2) % len(which)]]]
    out = Image.fromarray(np.clip(img, 0, 255).astype(np.uint8))
    draw = ImageDraw.Draw(out)
    sel = result["selection"]
    draw.rectangle((0, 0, out.width, 16), fill=(0, 0, 0))
    draw.text(
        (4, 2),
        f"{result['instruction']} -> tool {sel['tool']} (grasp {sel['grasp_part']}, act "
        f"{sel['function_part']}), target {sel['target']} ({sel['target_part']})",
        fill=(255, 255, 255),
    )
    rows = [(f"tool: {sel['tool']}", masks["tool"][1]), (f"target: {sel['target']}", masks["target"][1])]
    parts = {
        "tool_grasp": sel["grasp_part"],
        "tool_function": sel["function_part"],
        "target_function": sel["target_part"],
    }
    rows += [(f"{k.replace('_', ' ')}: {parts[k]}", COLORS[k]) for k in keys if k in a["regions"]]
    y0 = out.height - 6 - 14 * len(rows)
    draw.rectangle((4, y0 - 4, 200, out.height - 4), fill=(255, 255, 255))
    for i, (text, col) in enumerate(rows):
        y = y0 + 14 * i
        draw.rectangle((8, y + 2, 18, y + 12), fill=tuple(col))
        draw.text((24, y + 1), text, fill=(0, 0, 0))
    out.save(path)


def arrays_from_artifacts(result: dict, artifacts) -> dict:
    """What the figures need (``result["_arrays"]``), read back from a finished job's artifacts."""
    from types import SimpleNamespace

    from services.common.camera import Intrinsics
    from services.common.observation import rle_decode

    obs = result["observation"]
    sel = result["selection"]
    images = artifacts.get_arrays(obs["arrays"])
    regions = {}
    for key, r in result["regions"].items():
        a = artifacts.get_arrays(r["artifacts"]["data"])
        regions[key] = SimpleNamespace(points=a["points"], points_world=a.get("points_world", a["points"]))
    return {
        "rgb": images["rgb"],
        "depth": images["depth"],
        "masks": {n: rle_decode(o["rle"]) for n, o in result["objects"].items() if o.get("rle")},
        "tool_id": sel["tool"],
        "target_id": sel["target"],
        "regions": regions,
        "K": Intrinsics(**obs["intrinsics"]),
    }
