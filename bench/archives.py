"""Gateway memory and liveness under archive uploads: a real `grow2 serve` (Celery mode on its own Redis, no
workers, so jobs only queue) receives three maximal archives at once — scene-kit folders packed up to the
body limit — while /healthz is polled; prints the gateway's peak RSS against its idle RSS and the /healthz
latency p50 / p99 (target < 100 ms).

    python bench/archives.py [--folders 60] [--rounds 2]
"""

from __future__ import annotations

import argparse
import io
import os
import signal
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.redis_server import free_port, start_redis  # noqa: E402

GROW2 = str(Path(sys.executable).with_name("grow2"))


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def archive(folder: Path, copies: int) -> bytes:
    """A .tar of ``copies`` copies of one scene folder (PNG does not compress: the body limit binds)."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as t:
        for i in range(copies):
            t.add(folder, arcname=f"scenes/s{i:03d}")
    return buf.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--folders", type=int, default=0, help="folders per archive (0: as many as fit the body limit)"
    )
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    from services.common.settings import Settings

    limit = Settings().max_body_bytes
    tmp = Path(tempfile.mkdtemp(prefix="grow2-archives-"))
    port, http_port = free_port(), free_port()
    redis_proc = start_redis(port, tmp)
    url = f"redis://127.0.0.1:{port}/0"
    subprocess.run(
        [GROW2, "scene", "sample", "--task", "cut", "--seed", "3", "--out", str(tmp / "scene")], check=True
    )
    files = [p for p in (tmp / "scene").rglob("*") if p.is_file()]
    members = Settings().max_archive_members
    copies = args.folders or max(1, (members - 1) // (len(files) + 2))  # + the folder entries
    body = archive(tmp / "scene", copies)
    while len(body) > 0.98 * limit and copies > 1:  # the body limit binds first: fewer folders
        copies = int(copies * 0.98 * limit / len(body))
        body = archive(tmp / "scene", copies)
    env = {
        **os.environ,
        "GROW2_BROKER_URL": url,
        "GROW2_ARTIFACTS_DIR": str(tmp / "art"),
        "GROW2_MAX_ACTIVE_JOBS": "100000",
        "GROW2_RATE_LIMIT_PER_MINUTE": "100000",
        "GROW2_MAX_BATCH": "1000",
    }
    gw = subprocess.Popen(
        [GROW2, "serve", "--host", "127.0.0.1", "--port", str(http_port)],
        env=env,
        stdout=open(tmp / "gw.log", "w"),  # noqa: SIM115
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    base = f"http://127.0.0.1:{http_port}"
    try:
        for _ in range(300):
            try:
                if httpx.get(f"{base}/healthz", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        idle = rss_mb(gw.pid)
        lat, peak, stop = [], [idle], threading.Event()

        def poll() -> None:
            with httpx.Client(timeout=10) as c:
                while not stop.is_set():
                    t = time.perf_counter()
                    c.get(f"{base}/healthz")
                    lat.append(time.perf_counter() - t)
                    peak.append(rss_mb(gw.pid))
                    time.sleep(0.02)

        threading.Thread(target=poll, daemon=True).start()
        codes = []
        t0 = time.perf_counter()
        for _ in range(args.rounds):

            def up(_i: int) -> None:
                with httpx.Client(timeout=600) as c:
                    r = c.post(f"{base}/v1/batches/archive", files={"archive": ("a.tar", body)})
                    codes.append(r.status_code)

            ts = [threading.Thread(target=up, args=(i,)) for i in range(3)]
            for t in ts:
                t.start()
            for t in ts:
                t.join()
        spent = time.perf_counter() - t0
        time.sleep(0.5)
        stop.set()
        ms = np.array(lat) * 1e3
        print(
            f"archives: {args.rounds} rounds of 3 concurrent {len(body) / 2**20:.1f} MiB archives "
            f"({copies} scene folders, {copies * (len(files) + 2)} members each; limits {limit / 2**20:.0f} MiB body, "
            f"{members} members) in {spent:.1f} s; statuses {sorted(set(codes))}"
        )
        print(
            f"gateway RSS: idle {idle:.0f} MB, peak {max(peak):.0f} MB (+{max(peak) - idle:.0f} MB; "
            f"{(max(peak) - idle) / (3 * len(body) / 2**20):.2f}× the bytes in flight)"
        )
        print(
            f"/healthz meanwhile: n={len(ms)} p50 {np.percentile(ms, 50):.1f} ms, p99 {np.percentile(ms, 99):.1f} ms, "
            f"max {ms.max():.1f} ms (target p99 < 100 ms)"
        )
    finally:
        os.killpg(gw.pid, signal.SIGTERM)
        gw.wait(20)
        redis_proc.terminate()
        redis_proc.wait(10)
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
