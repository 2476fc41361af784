"""Benchmarks as jobs (``POST /v1/benchmarks``): the physics benchmark's episodes run as jobs on the
service's own workers, fed a few at a time by the gateway, collected as they end.

A benchmark is a job record whose request is ``{"benchmark": spec}`` (so it has an owner, events, SSE,
cancel and the stall rule like any job) and which no stage graph runs. Each episode
(``method/task/seed/trial``) is a job of its own:

- ``pipeline`` and ``single-view``: an ordinary ground job with ``options.simulate`` (its ``simulate``
  stage executes the plan on the ``simulator`` queue);
- ``oracle``, ``random-tool`` and ``icp-oneshot``: a job of one ``episode`` stage on the ``simulator``
  queue (``services.benchmarks.episodes``).

:func:`feed_once` (the gateway calls it every second) keeps at most ``window`` episodes in flight per
benchmark, records each ended episode in the benchmark's outputs (``episode/<item>``: its record, stored
once — a finished episode is never lost or re-run) and the episode job's id (``launch/<item>``), and
finishes the benchmark with its summary when every episode has ended. A killed worker costs only the
episodes it was running, which the reaper re-sends as it does for any job. Light (json, numpy): the gateway
imports it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from services.common.episodes import (
    DIRECT_METHODS,
    PIPELINE_METHODS,
    failed_episode,
    finite,
    pipeline_body,
    pipeline_record,
    scene_entries,
    summarise,
    table,
)
from services.common.jobs import FINAL

log = logging.getLogger(__name__)


def plan_episodes(spec: dict) -> list[tuple[str, dict]]:
    """``(item, job record)`` per episode of a validated benchmark request, in run order (method, task,
    scene, trial); item = ``"method/task/seed/trial"``."""
    from services.common.schemas import GroundRequest

    entries = scene_entries(spec["tasks"], int(spec["scenes"]))
    out = []
    for m in spec["methods"]:
        for t in spec["tasks"]:
            for k, e in enumerate(entries[t]):
                for trial in range(int(spec["trials"])):
                    item = f"{m}/{t}/{e['seed']}/{trial}"
                    if m in PIPELINE_METHODS:
                        opts = {**(spec.get("options") or {}), **PIPELINE_METHODS[m]}
                        record = GroundRequest.model_validate(
                            pipeline_body(t, e["seed"], trial, spec["mode"], opts)
                        ).record()
                    else:
                        assert m in DIRECT_METHODS
                        record = {
                            "episode": {
                                "method": m,
                                "task": t,
                                "seed": e["seed"],
                                "trial": trial,
                                "tool": e["tools_ok"][0],
                                "mode": spec["mode"],
                                "plan_timeout": float(spec["plan_timeout"]),
                                "picture": k == 0 and trial == 0,  # one picture per method and task
                            }
                        }
                    out.append((item, record))
    return out


def episode_record(item: str, job: dict | None, mode: str) -> dict:
    """The episode record of an ended job (None: its record expired before it was collected)."""
    method, task, seed, trial = item.split("/")
    if job is None:
        rec = failed_episode(task, mode, "lost", "the episode's job record expired")
    elif method in PIPELINE_METHODS:
        rec = pipeline_record(job, task, mode)
    elif job["status"] == "succeeded":
        rec = dict(job["result"])
    else:
        rec = failed_episode(task, mode, "episode", job.get("error") or job["status"])
    spent = float((job or {}).get("finished") or 0.0) - float((job or {}).get("created") or 0.0)
    return rec | {
        "method": method,
        "task": task,
        "seed": int(seed),
        "trial": int(trial),
        "episode_s": round(max(spent, 0.0), 3),
        "job": (job or {}).get("id"),
    }


def records_of(outputs: dict) -> tuple[dict[str, dict], dict[str, str]]:
    """A benchmark's stored outputs → (item → episode record, item → episode job id)."""
    eps = {k.split("/", 1)[1]: v for k, v in outputs.items() if k.startswith("episode/")}
    jobs = {k.split("/", 1)[1]: v["job"] for k, v in outputs.items() if k.startswith("launch/")}
    return eps, jobs


def cancel_episodes(store, bench_id: str, reason: str) -> int:
    """Cancel the benchmark's episode jobs that have not ended; returns how many."""
    eps, launched = records_of(store.outputs(bench_id))
    return sum(
        bool(store.finish(j, "cancelled", error=reason)) for it, j in launched.items() if it not in eps
    )


def summary(spec: dict, records: list[dict]) -> dict:
    """The table so far: success per method and task (± std over trials), failures by stage, times, the
    thresholds the episodes were checked with; NaN (nothing finished yet) as None."""
    th = next((r["thresholds"] for r in records if r.get("thresholds")), {})
    s = summarise(
        records, spec["methods"], spec["tasks"], int(spec["trials"]), spec["mode"], int(spec["scenes"]), th
    )
    pics = {
        f"{r['method']}/{r['task']}": [
            f"/v1/artifacts/{r['pictures']['png']}",
            f"/v1/artifacts/{r['pictures']['gif']}",
        ]
        for r in records
        if isinstance(r.get("pictures"), dict)
    }
    s |= {"pictures": pics}
    return finite(s | {"table": table(s)})


def feed_once(
    store,
    bench_id: str,
    start: Callable[[dict, str, str], str],
    window: int,
    plans: dict[str, list[tuple[str, dict]]],
) -> str:
    """One round for one benchmark: collect ended episodes, launch more (up to ``window`` in flight) with
    ``start(record, key, bench_id) -> job id``, finish the benchmark when all have ended, cancel its
    episodes when it was cancelled. ``plans`` caches each benchmark's episode list. Returns its status."""
    bench = store.get(bench_id)
    if bench is None:
        plans.pop(bench_id, None)
        return "gone"
    outputs = store.outputs(bench_id)
    eps, launched = records_of(outputs)
    running = [it for it in launched if it not in eps]
    if bench["status"] in FINAL:  # cancelled (or failed): nothing more runs
        cancel_episodes(store, bench_id, f"benchmark {bench_id} {bench['status']}")
        plans.pop(bench_id, None)
        return bench["status"]
    spec = store.request(bench_id)["benchmark"]
    if bench["status"] == "queued":  # first round: the benchmark is running (one stage_start event)
        store.stage_start(bench_id, "episodes", None)
    if bench_id not in plans:
        plans[bench_id] = plan_episodes(spec)
    plan = plans[bench_id]
    for it in running:
        job = store.get(launched[it])
        if job is None or job["status"] in FINAL:
            rec = episode_record(it, job, spec["mode"])
            store.stage_end(bench_id, "episode", it, rec, rec["episode_s"])
            eps[it] = rec
    running = [it for it in launched if it not in eps]
    for it, record in plan:
        if len(running) >= window:
            break
        if it in launched:
            continue
        job_id = start(record, bench.get("key") or "", bench_id)
        if not store.stage_end(bench_id, "launch", it, {"job": job_id}, 0.0):  # another gateway won
            store.finish(job_id, "cancelled", error="launched twice")
            continue
        launched[it] = job_id
        running.append(it)
    store.touch(bench_id)
    if len(eps) == len(plan):
        records = [eps[it] for it, _ in plan]
        store.finish(bench_id, "succeeded", result=summary(spec, records) | {"episodes": len(records)})
        plans.pop(bench_id, None)
        return "succeeded"
    return "running"
