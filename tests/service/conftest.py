"""Real Redis (a server of the test session's own on a free port, ``tests/redis_server.py``) and real
`grow2 worker` processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import redis

from tests.redis_server import database

ROOT = Path(__file__).resolve().parents[2]
GROW2 = str(Path(sys.executable).with_name("grow2"))


def _own_redis() -> tuple[redis.Redis, str]:
    url = database(13)
    return redis.Redis.from_url(url), url


# Short limits so a lost task is redelivered within a minute.
LIMITS = {"soft_time_limit": 50, "hard_time_limit": 55, "visibility_timeout": 60}


def service_env_for(url: str, artifacts: Path) -> dict:
    """Env for workers sharing one broker and one artifact folder."""
    return {
        **os.environ,
        "GROW2_BROKER_URL": url,
        "GROW2_ARTIFACTS_DIR": str(artifacts),
        **{f"GROW2_{k.upper()}": str(v) for k, v in LIMITS.items()},
        "HF_HUB_OFFLINE": "1",
        "TOKENIZERS_PARALLELISM": "false",
    }


def gateway_for(env: dict, **settings):
    """An in-process gateway (FastAPI TestClient) in Celery mode with the workers' settings."""
    from fastapi.testclient import TestClient

    from services.common.settings import Settings
    from services.gateway.app import create_app

    s = Settings(
        broker_url=env["GROW2_BROKER_URL"], artifacts_dir=env["GROW2_ARTIFACTS_DIR"], **LIMITS, **settings
    )
    return TestClient(create_app(s))


@pytest.fixture
def service_env(tmp_path):
    """Env for a gateway + workers on a database of the session's own Redis, flushed before and after."""
    r, url = _own_redis()
    r.flushdb()
    yield service_env_for(url, tmp_path / "artifacts")
    r.flushdb()


class Workers:
    """Starts `grow2 worker` subprocesses (own process groups) and stops them."""

    def __init__(self, env: dict, logdir: Path) -> None:
        self.env, self.logdir, self.procs = env, logdir, []

    def start(self, queues: str, name: str, extra_env: dict | None = None) -> subprocess.Popen:
        log = open(self.logdir / f"worker-{name}-{len(self.procs)}.log", "w")  # noqa: SIM115
        p = subprocess.Popen(
            [
                GROW2,
                "worker",
                "--queues",
                queues,
                "--name",
                f"{name}-{len(self.procs)}@%h",
                "--loglevel",
                "INFO",
            ],
            env={**self.env, **(extra_env or {})},
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.procs.append(p)
        return p

    def wait_ready(self, queues: list[str], timeout: float = 120.0) -> None:
        from services.common.jobs import RedisJobStore

        store = RedisJobStore(self.env["GROW2_BROKER_URL"])
        deadline = time.time() + timeout
        while time.time() < deadline:
            live = store.workers()
            if all(live.get(q) for q in queues):
                return
            for p in self.procs:
                if p.poll() is not None:
                    raise RuntimeError(f"a worker exited with {p.returncode}: see {self.logdir}")
            time.sleep(0.2)
        raise TimeoutError(f"no worker for {queues} after {timeout} s")

    def kill(self, p: subprocess.Popen) -> None:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(10)

    def stop_all(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


@pytest.fixture
def workers(service_env, tmp_path):
    w = Workers(service_env, tmp_path)
    yield w
    w.stop_all()
