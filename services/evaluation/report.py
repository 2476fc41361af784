"""Tables (markdown), JSON summaries (written atomically) and bar charts of evaluation results."""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

ARROWS = {"KLD": "↓", "MAE": "↓"}


def _fmt(v: float, digits: int) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def table(rows: dict[str, dict[str, float]], metrics: list[str], first: str = "", digits: int = 3) -> str:
    """A markdown table: one row per key, one column per metric (with ↑/↓), plus ``n`` when present."""
    has_n = any("n" in r for r in rows.values())
    head = [first] + [f"{m} ({ARROWS.get(m, '↑')})" for m in metrics] + (["n"] if has_n else [])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, r in rows.items():
        cells = [k] + [_fmt(r.get(m), digits) for m in metrics] + ([str(r.get("n", ""))] if has_n else [])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _clean(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    return o


def write_json(path: Path, obj: dict) -> None:
    """Write ``obj`` as JSON (NaN → null) via a temporary file and a rename: never half-written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(_clean(obj), f, indent=1, sort_keys=False)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: Path, text: str) -> None:
    """Atomic text write (see :func:`write_json`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def bar_chart(path: Path, groups: dict[str, dict[str, float]], metrics: list[str], title: str) -> None:
    """Grouped bars: one group per key of ``groups`` (e.g. task types), one bar per metric (values in
    [0, 1]); written as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    keys = list(groups)
    x = np.arange(len(keys))
    w = 0.8 / max(1, len(metrics))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.7 * len(keys) + 2), 3.6), dpi=120)
    for i, m in enumerate(metrics):
        vals = [groups[k].get(m, float("nan")) for k in keys]
        ax.bar(x + (i - (len(metrics) - 1) / 2) * w, vals, w, label=m)
    ax.set_xticks(x, keys, rotation=30, ha="right")
    ax.set_ylim(0, 1)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)
