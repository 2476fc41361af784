"""``grow2 scene show``: one PNG with RGB, a depth colour map and instance / part overlays with legends."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from services.simulator.io import load_images, load_record


def _palette(n: int) -> np.ndarray:
    cmap = plt.get_cmap("tab20")
    return np.array([cmap(i % 20)[:3] for i in range(n)])


def _overlay(
    rgb: np.ndarray, labels: np.ndarray, colors: dict[int, np.ndarray], alpha: float = 0.6
) -> np.ndarray:
    out = rgb.astype(np.float64) / 255.0 * 0.5
    for lab, col in colors.items():
        m = labels == lab
        out[m] = (1 - alpha) * rgb[m] / 255.0 + alpha * col
    return np.clip(out, 0, 1)


def show_scene(folder: str | Path, out: str | Path | None = None) -> Path:
    """Write the overview figure of a scene folder; returns its path (default ``DIR/overview.png``)."""
    folder = Path(folder)
    rec, _ = load_record(folder)
    img = load_images(folder)
    out = Path(out) if out else folder / "overview.png"
    fig, axes = plt.subplots(2, 2, figsize=(15, 11))
    ax = axes[0, 0]
    ax.imshow(img["rgb"])
    ax.set_title(f'RGB — task: {rec["task"]}  "{rec["instruction"]}"')
    ax = axes[0, 1]
    d = np.where(img["depth"] > 0, img["depth"], np.nan)
    im = ax.imshow(d, cmap="turbo")
    fig.colorbar(im, ax=ax, fraction=0.035, label="depth [m]")
    ax.set_title("depth (z, metres)")

    objs = rec["objects"]
    pal = _palette(len(objs))
    inst_colors = {o["instance_id"]: pal[i] for i, o in enumerate(objs)}
    acc = {a["object_id"] for a in rec["acceptable_tools"]}
    ax = axes[1, 0]
    ax.imshow(_overlay(img["rgb"], img["instance"], inst_colors))
    ax.legend(
        handles=[
            Patch(
                color=inst_colors[o["instance_id"]],
                label=f"{o['instance_id']} {o['name']} ({o['role']}{', ok' if o['instance_id'] in acc else ''}"
                f", vis {o['visible_fraction']:.0%})",
            )
            for o in objs
        ],
        loc="upper left",
        fontsize=8,
        framealpha=0.85,
    )
    ax.set_title("instances (ok = acceptable tool)")

    parts = [(o["name"], p) for o in objs for p in o["parts"]]
    ppal = _palette(len(parts))
    part_colors = {p["part_id"]: ppal[i] for i, (_, p) in enumerate(parts)}
    present = set(np.unique(img["parts"]).tolist())
    ax = axes[1, 1]
    ax.imshow(_overlay(img["rgb"], img["parts"], part_colors, 0.75))
    ax.legend(
        handles=[
            Patch(color=part_colors[p["part_id"]], label=f"{n}: {p['name']}")
            for n, p in parts
            if p["part_id"] in present
        ],
        loc="upper left",
        fontsize=7,
        ncol=2,
        framealpha=0.85,
    )
    ax.set_title("parts")
    for a in axes.ravel():
        a.set_axis_off()
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return out
