"""Every Python block in the README is an ``examples/`` script, verbatim, and every one of them runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
BLOCKS = re.findall(r"`(examples/\w+\.py)`[^\n]*:\n\n```python\n(.*?)```", README, re.S)


def test_every_python_block_is_an_example_script_verbatim():
    assert len(BLOCKS) == README.count("```python"), "a Python block in README.md is not an examples/ script"
    for path, code in BLOCKS:
        assert (ROOT / path).read_text() == code, f"README's block for {path} differs from the file"


@pytest.mark.slow
@pytest.mark.parametrize("path", [p for p, _ in BLOCKS])
def test_each_example_runs(path, tmp_path):
    r = subprocess.run(
        [sys.executable, str(ROOT / path)], cwd=tmp_path, capture_output=True, text=True, timeout=900
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip(), "an example prints what it found"
