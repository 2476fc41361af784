"""docker-compose.yml stays valid without Docker: every command parses with the real CLI, every queue has a
worker, GPU services reserve a GPU, and each image installs exactly its own extra."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import click
import pytest
import yaml
from typer.main import get_command

from services.cli import app
from services.pipeline.graph import QUEUES

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
SERVICES = COMPOSE["services"]


def _parse(argv: list[str]) -> click.Context:
    assert argv[0] == "grow2", argv
    cli = get_command(app)
    ctx = cli.make_context("grow2", argv[1:2], resilient_parsing=False)
    sub = cli.get_command(ctx, argv[1])
    assert sub is not None, f"no command {argv[1]!r}"
    return sub.make_context(argv[1], argv[2:])


@pytest.mark.parametrize("name", [n for n, s in SERVICES.items() if s.get("command", [""])[0] == "grow2"])
def test_commands_and_healthchecks_parse(name):
    svc = SERVICES[name]
    _parse(svc["command"])
    hc = svc.get("healthcheck", {}).get("test", [])
    assert hc, f"{name} has no healthcheck"
    if hc[1] == "grow2":
        _parse(hc[1:])


def test_every_queue_has_a_worker_and_gpu_services_reserve_one():
    served = set()
    for svc in SERVICES.values():
        cmd = svc.get("command", [])
        if cmd[:2] == ["grow2", "worker"]:
            served |= set(cmd[cmd.index("--queues") + 1].split(","))
    assert served == set(QUEUES)
    for name in ("segmenter", "reconstructor", "reasoner"):
        devices = SERVICES[name]["deploy"]["resources"]["reservations"]["devices"]
        assert devices[0]["capabilities"] == ["gpu"]
    assert "--appendonly" in SERVICES["redis"]["command"]


def test_each_dockerfile_installs_exactly_its_extra():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for name, svc in SERVICES.items():
        build = svc.get("build")
        if not build:
            continue
        text = (ROOT / build["dockerfile"]).read_text()
        installed = re.findall(r'pip install [^\n]*"\.\[([a-z,]+)\]"', text)
        assert installed == [name], (name, installed)
        assert name in extras


def test_each_worker_gets_only_its_own_model_settings():
    """No worker builds another service's model: the segmenter's box fallback has SEGMENTER_VLM_*, never
    REASONER_*, and the gateway has no model settings at all (it reads the workers' heartbeats)."""
    prefixes = {"reasoner": "REASONER_", "segmenter": "SEGMENTER_", "reconstructor": "RECONSTRUCTOR_"}
    for name, svc in SERVICES.items():
        env = svc.get("environment") or {}
        for other, prefix in prefixes.items():
            if other != name:
                assert not [k for k in env if k.startswith(prefix)], (name, prefix)
