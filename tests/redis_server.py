"""A Redis server of the test session's own: started on a free port in a temporary folder, stopped at exit.

Tests and benchmarks never use (or flush) a Redis they did not start. ``redis-server`` must be on PATH
(Debian's ``redis-server`` package; the CI machine has it).
"""

from __future__ import annotations

import atexit
import shutil
import socket
import subprocess
import tempfile
import time
from functools import lru_cache
from pathlib import Path

import redis


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_redis(port: int, folder: Path, aof: bool = False) -> subprocess.Popen:
    """``redis-server`` on 127.0.0.1:``port`` with its files in ``folder``; returns once it answers PING."""
    exe = shutil.which("redis-server")
    if exe is None:
        raise RuntimeError("redis-server is not installed (apt-get install redis-server)")
    args = [exe, "--port", str(port), "--bind", "127.0.0.1", "--dir", str(folder), "--save", ""]
    args += ["--appendonly", "yes" if aof else "no"]
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    r = redis.Redis(port=port)
    deadline = time.time() + 10
    while time.time() < deadline:
        if p.poll() is not None:
            raise RuntimeError(f"redis-server exited with {p.returncode} on port {port}")
        try:
            r.ping()
            return p
        except redis.exceptions.ConnectionError:
            time.sleep(0.05)
    p.kill()
    raise RuntimeError(f"redis-server did not answer on port {port} within 10 s")


@lru_cache(maxsize=1)
def session_redis() -> str:
    """The URL (database 0) of this process's own Redis, started on first use and stopped at exit."""
    folder = Path(tempfile.mkdtemp(prefix="grow2-redis-"))
    port = free_port()
    p = start_redis(port, folder)

    def stop() -> None:
        p.terminate()
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
        shutil.rmtree(folder, ignore_errors=True)

    atexit.register(stop)
    return f"redis://127.0.0.1:{port}/0"


def database(n: int) -> str:
    """URL of database ``n`` of the session's own Redis."""
    return session_redis().rsplit("/", 1)[0] + f"/{n}"
