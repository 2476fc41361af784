"""Added latency of the service path (HTTP → gateway → Celery → Redis → workers) over embedded mode, and
50 concurrent jobs with none lost. Prints the figures and the ratio.

    python bench/service.py [--n 20] [--concurrent 50] [--replicas 1]

Starts its own Redis server (a free port, a temporary folder; never the machine's), its own `grow2 serve` and
two solo workers (``--replicas`` of each). Cheap requests (scene kit, oracle reconstruction, 2 views, no plan) so the orchestration
overhead is visible.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import redis

ROOT = Path(__file__).resolve().parents[1]
GROW2 = str(Path(sys.executable).with_name("grow2"))
BODY = {
    "scene": {"task": "lift", "seed": 1},
    "options": {"reconstructor": "oracle", "plan": False, "n_views": 2},
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--concurrent", type=int, default=50)
    ap.add_argument(
        "--replicas",
        type=int,
        default=1,
        help="solo workers per queue group (embedded mode runs fan-out items on 4 threads)",
    )
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="grow2-bench-"))
    redis_port = free_port()
    redis_proc = subprocess.Popen(
        ["redis-server", "--port", str(redis_port), "--bind", "127.0.0.1", "--dir", str(tmp), "--save", ""],
        stdout=subprocess.DEVNULL,
    )
    url = f"redis://127.0.0.1:{redis_port}/0"
    for _ in range(200):
        try:
            redis.Redis.from_url(url).ping()
            break
        except redis.exceptions.ConnectionError:
            time.sleep(0.05)
    env = {
        **os.environ,
        "GROW2_BROKER_URL": url,
        "GROW2_ARTIFACTS_DIR": str(tmp / "art"),
        "HF_HUB_OFFLINE": "1",
        "GROW2_MAX_ACTIVE_JOBS": "1000",
        "GROW2_RATE_LIMIT_PER_MINUTE": "100000",
    }
    port = free_port()
    procs = [
        subprocess.Popen(
            [GROW2, "worker", "--queues", q, "--name", f"b{i}-{k}@%h", "--loglevel", "WARNING"],
            env=env,
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for i, q in enumerate(["reasoner,segmenter,simulator", "reconstructor,grounder,planner"])
        for k in range(args.replicas)
    ]
    procs.append(
        subprocess.Popen(
            [GROW2, "serve", "--port", str(port)],
            env=env,
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    )
    try:
        http = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=300)
        deadline = time.time() + 180
        while time.time() < deadline:
            try:
                if http.get("/readyz").status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.5)
        else:
            raise SystemExit("service did not become ready")
        from services.common.schemas import GroundRequest
        from services.common.settings import Settings
        from services.pipeline.runner import context_for, run_embedded

        ctx = context_for(Settings(broker_url=None, artifacts_dir=tmp / "emb"))
        record = GroundRequest(**BODY).record()

        emb_t: list[dict] = []
        svc_t: list[dict] = []

        def embedded() -> float:
            t = time.perf_counter()
            job = run_embedded(ctx, record)
            dt = time.perf_counter() - t
            assert job["status"] == "succeeded", job["error"]
            emb_t.append(job["result"]["timings"])
            return dt

        def service() -> tuple[float, float]:
            t = time.perf_counter()
            r = http.post("/v1/ground", params={"wait": 120}, json=BODY)
            dt = time.perf_counter() - t
            job = r.json()
            assert job["status"] == "succeeded", job
            svc_t.append(job["result"]["timings"])
            return dt, job["finished"] - job["created"]

        embedded(), service()  # warm caches (scene sampling, models) on both sides
        emb, svc, inner = [], [], []
        for _ in range(args.n):
            emb.append(embedded())
            s, j = service()
            svc.append(s)
            inner.append(j)
        pe, ps, pj = (statistics.median(x) * 1000 for x in (emb, svc, inner))
        print(f"p50 embedded (in-process)               {pe:8.1f} ms")
        print(f"p50 service (HTTP+gateway+Celery+Redis) {ps:8.1f} ms")
        print(f"added at p50                            {ps - pe:8.1f} ms  (ratio {ps / pe:.3f})")
        paired = statistics.median(b - a for a, b in zip(emb, svc, strict=True)) * 1000
        print(
            f"  median of paired differences (each service run − the embedded run before it) {paired:6.1f} ms"
        )
        print(f"  of which HTTP + gateway (client wall − job created→finished) {ps - pj:6.1f} ms")
        # Per stage (first start → last end), median ms: fan-out stages show the cost of serial items.
        print(f"  {'stage':16s}{'embedded':>10s}{'service':>10s}")
        se = ss = 0.0
        for stage in emb_t[-1]:
            e = statistics.median(t.get(stage, 0.0) for t in emb_t[1:]) * 1000
            v = statistics.median(t.get(stage, 0.0) for t in svc_t[1:]) * 1000
            se, ss = se + e, ss + v
            print(f"  {stage:16s}{e:10.1f}{v:10.1f}")
        print(
            f"  {'sum of stages':16s}{se:10.1f}{ss:10.1f}   between stages (hops, joins): "
            f"embedded {pe - se:.1f} ms, service job {pj - ss:.1f} ms"
        )
        # The same without the stages' own compute: wall − Σ stage spans, paired per run. Stage spans differ
        # between the two for reasons that are not orchestration (which process has which libraries loaded,
        # threads of one process vs two), so this is the overhead of the path itself.
        outside = [
            (s - sum(tv.values()) - e + sum(te.values())) * 1000
            for e, s, te, tv in zip(emb, svc, emb_t[1:], svc_t[1:], strict=True)
        ]
        print(
            f"added outside the stages (hops, joins, store, HTTP; paired median) {statistics.median(outside):6.1f} ms"
            f"  p90 {statistics.quantiles(outside, n=10)[-1]:.1f} ms"
        )
        # Concurrency: submit all at once, wait, check each job ended once.
        t0 = time.perf_counter()
        with ThreadPoolExecutor(args.concurrent) as pool:
            ids = list(
                pool.map(lambda _: http.post("/v1/jobs", json=BODY).json()["id"], range(args.concurrent))
            )
        statuses = {}
        deadline = time.time() + 1800
        while time.time() < deadline and len(statuses) < len(ids):
            for i in ids:
                if i not in statuses:
                    st = http.get(f"/v1/jobs/{i}").json()["status"]
                    if st in ("succeeded", "failed", "cancelled"):
                        statuses[i] = st
            time.sleep(0.5)
        wall = time.perf_counter() - t0
        finals = []
        for i in ids:
            text = http.get(f"/v1/jobs/{i}/events").text
            finals.append(
                sum(
                    json.loads(line[6:]).get("status") in ("succeeded", "failed", "cancelled")
                    for line in text.splitlines()
                    if line.startswith("data: ")
                )
            )
        ok = sum(s == "succeeded" for s in statuses.values())
        print(
            f"{args.concurrent} concurrent jobs: {ok} succeeded, {len(ids) - len(statuses)} unfinished, "
            f"final events per job {sorted(set(finals))}; {wall:.1f} s ({len(ids) / wall:.2f} jobs/s)"
        )
    finally:
        for p in procs:
            with __import__("contextlib").suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            p.wait(30)
        redis_proc.terminate()
        redis_proc.wait(10)


if __name__ == "__main__":
    main()
