"""Fault injection against the running service (Celery mode, its own Redis with AOF, two solo workers),
default settings unless given: prints how many jobs ended, how long after the fault, and with how many final
events each.

    python bench/faults.py [--jobs 20] [--redis-jobs 10] [--lease 120]

1. SIGKILL the worker serving ``grounder`` while jobs run (mid-stage and mid-fan-out), restart it: every
   job must end within 5 minutes of the restart, each with exactly one final event.
2. Restart Redis (AOF) while jobs run: every job must end within 5 minutes.
3. Kill the grounder worker for good: its jobs must fail with a clear reason (no live worker for the
   queue) within a lease or two, none hangs.
"""

from __future__ import annotations

import argparse
import os
import shutil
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
BODY = {"scene": {"task": "pound", "seed": 2}, "options": {"plan": False, "n_views": 8}}
FINAL = ("succeeded", "failed", "cancelled")


def worker(env: dict, queues: str, name: str, log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [GROW2, "worker", "--queues", queues, "--name", f"{name}@%h", "--loglevel", "WARNING"],
        env=env,
        cwd=ROOT,
        stdout=open(log, "w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def wait_workers(store, queues: list[str], timeout: float = 180) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            live = store.workers()
            if all(live.get(q) for q in queues):
                return
        except Exception:
            pass
        time.sleep(0.3)
    raise TimeoutError(f"no workers for {queues}")


def wait_all(client, ids: list[str], timeout: float) -> dict[str, dict]:
    done, deadline = {}, time.time() + timeout
    while time.time() < deadline and len(done) < len(ids):
        for i in ids:
            if i in done:
                continue
            try:
                j = client.get(f"/v1/jobs/{i}").json()
            except Exception:
                continue
            if j.get("status") in FINAL:
                done[i] = j | {"ended_at": time.time()}
        time.sleep(0.5)
    return done


def finals(store, job_id: str) -> int:
    return sum(e["type"] == "job" and e.get("status") in FINAL for e in store.events(job_id))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--redis-jobs", type=int, default=10)
    ap.add_argument("--lease", type=float, default=120.0, help="GROW2_LEASE (default: the service's)")
    args = ap.parse_args()
    from fastapi.testclient import TestClient

    from services.common.jobs import RedisJobStore
    from services.common.settings import Settings
    from services.gateway.app import create_app

    tmp = Path(tempfile.mkdtemp(prefix="grow2-faults-"))
    port = free_port()
    url = f"redis://127.0.0.1:{port}/0"
    server = start_redis(port, tmp, aof=True)
    env = {
        **os.environ,
        "GROW2_BROKER_URL": url,
        "GROW2_ARTIFACTS_DIR": str(tmp / "art"),
        "GROW2_LEASE": str(args.lease),
        "HF_HUB_OFFLINE": "1",
        "GROW2_MAX_ACTIVE_JOBS": "1000",
        "GROW2_RATE_LIMIT_PER_MINUTE": "100000",
    }
    settings = Settings(
        broker_url=url,
        artifacts_dir=tmp / "art",
        lease=args.lease,
        max_active_jobs=1000,
        rate_limit_per_minute=100000,
    )
    store = RedisJobStore(url)
    a = worker(env, "reasoner,segmenter,simulator,reconstructor,planner", "a", tmp / "a.log")
    g = worker(env, "grounder", "g", tmp / "g.log")
    procs = [a, g]
    client = TestClient(create_app(settings))
    try:
        wait_workers(store, ["simulator", "grounder"])
        # 1. SIGKILL the grounder worker mid-stage, restart it.
        ids = [client.post("/v1/jobs", json=BODY).json()["id"] for _ in range(args.jobs)]
        deadline = time.time() + 120
        while (
            not any(
                e.get("stage") == "register" and e["type"] == "stage_start"
                for i in ids
                for e in store.events(i)
            )
            and time.time() < deadline
        ):
            time.sleep(0.02)
        os.killpg(g.pid, signal.SIGKILL)
        g.wait(10)
        time.sleep(2)
        g = worker(env, "grounder", "g2", tmp / "g2.log")
        procs.append(g)
        t_restart = time.time()
        done = wait_all(client, ids, 600)
        late = max((d["ended_at"] - t_restart for d in done.values()), default=float("nan"))
        ok = sum(d["status"] == "succeeded" for d in done.values())
        one = sum(finals(store, i) == 1 for i in ids)
        print(
            f"1. worker SIGKILLed mid-stage during {len(ids)} jobs: {len(done)}/{len(ids)} ended "
            f"({ok} succeeded), last {late:.0f} s after the restart (target <= 300 s), "
            f"exactly one final event: {one}/{len(ids)}"
        )
        # 2. Restart Redis (AOF) while jobs run.
        ids = [client.post("/v1/jobs", json=BODY).json()["id"] for _ in range(args.redis_jobs)]
        time.sleep(2.0)
        server.terminate()
        server.wait(10)
        time.sleep(2.0)
        server = start_redis(port, tmp, aof=True)
        t_restart = time.time()
        done = wait_all(client, ids, 600)
        late = max((d["ended_at"] - t_restart for d in done.values()), default=float("nan"))
        ok = sum(d["status"] == "succeeded" for d in done.values())
        print(
            f"2. Redis restarted during {len(ids)} jobs: {len(done)}/{len(ids)} ended ({ok} succeeded), "
            f"last {late:.0f} s after the restart (target <= 300 s)"
        )
        # 3. The grounder worker never returns.
        wait_workers(store, ["grounder"])
        ids = [client.post("/v1/jobs", json=BODY).json()["id"] for _ in range(3)]
        while not any(
            e.get("stage") == "register" and e["type"] == "stage_start" for i in ids for e in store.events(i)
        ):
            time.sleep(0.02)
        os.killpg(g.pid, signal.SIGKILL)
        t_kill = time.time()
        done = wait_all(client, ids, 4 * args.lease + 120)
        late = max((d["ended_at"] - t_kill for d in done.values()), default=float("nan"))
        reasons = sorted({(d.get("error") or "")[:90] for d in done.values()})
        print(
            f"3. worker gone for good during {len(ids)} jobs: {len(done)}/{len(ids)} ended, last {late:.0f} s "
            f"after the kill (lease {args.lease:.0f} s); reasons: {reasons}"
        )
    finally:
        client.app.state.gateway.close()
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
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
