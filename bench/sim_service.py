"""The physics benchmark through the service: `POST /v1/benchmarks` to a gateway in Celery mode on its own
Redis with ``--workers`` workers (each serving every queue), waits for the table, prints the wall time per
episode and the projection to 100 scenes, and each worker's RSS at the start and the end.

    python bench/sim_service.py [--methods oracle] [--tasks all] [--scenes 6] [--trials 1] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.redis_server import free_port, start_redis  # noqa: E402

GROW2 = str(Path(sys.executable).with_name("grow2"))
QUEUES = "reasoner,segmenter,simulator,reconstructor,grounder,planner"


def rss_mb(pid: int) -> float:
    total = 0.0
    for p in [pid, *_children(pid)]:
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1]) / 1024
        except OSError:
            pass
    return round(total, 1)


def _children(pid: int) -> list[int]:
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []
    out = [int(k) for k in kids]
    for k in list(out):
        out += _children(k)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--methods", default="oracle")
    ap.add_argument("--tasks", default="all")
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--trials", type=int, default=1, help="trials with different seeds (1-3)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    from fastapi.testclient import TestClient

    from services.common.jobs import RedisJobStore
    from services.common.settings import Settings
    from services.gateway.app import create_app

    tmp = Path(tempfile.mkdtemp(prefix="grow2-simsvc-"))
    port = free_port()
    url = f"redis://127.0.0.1:{port}/0"
    server = start_redis(port, tmp)
    env = {
        **os.environ,
        "GROW2_BROKER_URL": url,
        "GROW2_ARTIFACTS_DIR": str(tmp / "art"),
        "HF_HUB_OFFLINE": "1",
    }
    procs = [
        subprocess.Popen(
            [GROW2, "worker", "--queues", QUEUES, "--name", f"w{i}@%h", "--loglevel", "WARNING"],
            env=env,
            cwd=ROOT,
            stdout=open(tmp / f"w{i}.log", "w"),  # noqa: SIM115
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        for i in range(args.workers)
    ]
    store = RedisJobStore(url)
    try:
        deadline = time.time() + 300
        while len(store.workers().get("simulator", [])) < args.workers and time.time() < deadline:
            time.sleep(0.3)
        rss0 = [rss_mb(p.pid) for p in procs]
        s = Settings(broker_url=url, artifacts_dir=tmp / "art", benchmark_interval=0.5)
        with TestClient(create_app(s)) as client:
            body = {"methods": args.methods.split(","), "tasks": args.tasks.split(","), "scenes": args.scenes}
            body["trials"] = args.trials
            r = client.post("/v1/benchmarks", json=body)
            r.raise_for_status()
            bid, t0 = r.json()["id"], time.perf_counter()
            while True:
                b = client.get(f"/v1/benchmarks/{bid}").json()
                if b["status"] not in ("queued", "running"):
                    break
                time.sleep(1.0)
            wall = time.perf_counter() - t0
        rss1 = [rss_mb(p.pid) for p in procs]
        print(b["summary"]["table"])
        for e in b["episodes"]:
            if e["success"] is False:
                print(
                    f"  failed {e['item']}: {e['tool']}, {e['failure_stage']}: {(e['failure'] or '')[:100]}"
                )
        n = b["total"]
        print(
            f"{n} episodes ({b['status']}) in {wall:.0f} s with {args.workers} workers: {wall / n:.2f} s per "
            f"episode; 100 scenes of one method, one trial, would take {100 * wall / n / 60:.1f} min (target <= 15)"
        )
        print(f"worker RSS (MB, with children): start {rss0}, end {rss1}")
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        server.terminate()
        server.wait(10)


if __name__ == "__main__":
    main()
