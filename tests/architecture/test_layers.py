"""The import contracts of pyproject.toml ([tool.importlinter]) hold, and they do catch a violation: a
copy of the package with two deliberate breaks fails `lint-imports`, naming both contracts."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LINT = str(Path(sys.executable).with_name("lint-imports"))


def _lint(cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(cwd)}
    return subprocess.run([LINT, "--no-cache"], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_the_layering_holds():
    r = _lint(ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 broken" in r.stdout


def test_a_broken_layer_is_caught(tmp_path):
    shutil.copytree(
        ROOT / "services", tmp_path / "services", ignore=shutil.ignore_patterns("__pycache__", "assets")
    )
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    # A service importing another service, and the gateway importing open3d through a service module.
    fusion = tmp_path / "services" / "grounder" / "fusion.py"
    fusion.write_text(fusion.read_text() + "\nfrom services.planner import grasps  # noqa\n")
    deps = tmp_path / "services" / "gateway" / "deps.py"
    deps.write_text(deps.read_text() + "\nfrom services.common import render  # noqa  (imports open3d)\n")
    r = _lint(tmp_path)
    assert r.returncode != 0, r.stdout
    out = " ".join(r.stdout.split())
    assert "services.grounder.fusion -> services.planner.grasps" in out
    assert "no torch, transformers, open3d or sapien in the gateway or the client" in out and "BROKEN" in out
