"""The physics benchmark's summary: success per method and task (mean ± std over trials), failures by stage,
time per episode, and the markdown table shaped like the paper's Table 3."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from services.common.episodes import summarise as _summarise
from services.common.episodes import table
from services.simulator.physics.tasks import TaskThresholds

if TYPE_CHECKING:
    from services.benchmarks.sim import SimBenchSettings


def rss_mb() -> float:
    """This process's resident set size in MB (NaN where /proc is missing)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return float("nan")


def summarise(records: list[dict], cfg: SimBenchSettings) -> dict:
    """``services.common.episodes.summarise`` with the run's settings and the task thresholds."""
    return _summarise(
        records, cfg.methods, cfg.tasks, cfg.trials, cfg.mode, cfg.scenes, TaskThresholds().to_dict()
    )


__all__ = ["rss_mb", "summarise", "table"]
