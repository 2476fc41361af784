"""Versioned prompt files (the paper's appendix prompts; ``tool_selection`` adds a task-type field)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

DIR = Path(__file__).resolve().parent
VERSION = "v1"


@cache
def load(name: str, version: str = VERSION) -> str:
    """The text of prompt ``name`` (object_names, part_names, tool_selection) at ``version``."""
    path = DIR / f"{name}.{version}.txt"
    if not path.is_file():
        raise FileNotFoundError(f"no prompt {name!r} version {version!r} in {DIR}")
    return path.read_text()
