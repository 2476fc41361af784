"""The ``grow2`` command line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError

from services.cli_eval import bench_app, eval_app
from services.common.errors import Grow2Error
from services.common.vocab import FINAL

app = typer.Typer(help="GROW² — open-world affordance grounding for robot tool use.", no_args_is_help=True)
scene_app = typer.Typer(
    help="The scene kit: sample and inspect synthetic tabletop scenes.", no_args_is_help=True
)
app.add_typer(scene_app, name="scene")
app.add_typer(eval_app, name="eval")
app.add_typer(bench_app, name="bench")


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


@scene_app.command("sample")
def scene_sample(
    task: Annotated[str, typer.Option(help="Task type: pound, cut, lift, sweep, pour, scoop, stir, …")],
    out: Annotated[Path, typer.Option(help="Output folder (created atomically).")],
    seed: Annotated[int, typer.Option(help="Random seed; same seed → identical files.")] = 0,
    occlusion: Annotated[float, typer.Option(help="Fraction of a key object to hide, 0–0.9.")] = 0.0,
    candidates: Annotated[int | None, typer.Option(help="Number of candidate tools (default 3–5).")] = None,
    acceptable: Annotated[
        int | None, typer.Option(help="How many candidates suit the task (default 1–2).")
    ] = None,
    distractors: Annotated[int | None, typer.Option(help="Number of distractors (default 0–2).")] = None,
    intrinsics: Annotated[
        str | None,
        typer.Option(help="Camera intrinsics as JSON or a JSON file: {fx, fy, cx, cy, width, height}."),
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace OUT if it exists.")] = False,
) -> None:
    """Sample one scene for TASK and write its folder (see docs/scene-format.md)."""
    from services.common.camera import Intrinsics
    from services.simulator.io import write_scene
    from services.simulator.scene import sample_scene

    intr = None
    if intrinsics is not None:
        try:
            text = Path(intrinsics).read_text() if Path(intrinsics).is_file() else intrinsics
            intr = Intrinsics(**json.loads(text))
        except (ValueError, TypeError, ValidationError) as exc:
            _fail(f"invalid intrinsics: {exc}")
    if out.exists() and not overwrite:
        _fail(f"{out} already exists (pass --overwrite to replace it)")
    try:
        scene = sample_scene(
            task,
            seed,
            occlusion=occlusion,
            n_candidates=candidates,
            n_distractors=distractors,
            intrinsics=intr,
            n_acceptable=acceptable,
        )
        write_scene(scene, out, overwrite=overwrite)
    except Grow2Error as exc:
        _fail(str(exc))
    names = ", ".join(f"{o.category} ({o.role})" for o in scene.objects)
    typer.echo(f'{out}: "{scene.instruction}" — {names}')


@scene_app.command("show")
def scene_show(
    folder: Annotated[Path, typer.Argument(help="A scene folder written by `grow2 scene sample`.")],
    out: Annotated[Path | None, typer.Option(help="PNG to write (default FOLDER/overview.png).")] = None,
) -> None:
    """Write one PNG: RGB, depth colour map, instance and part overlays with legends."""
    from services.simulator.show import show_scene

    try:
        path = show_scene(folder, out)
    except (FileNotFoundError, KeyError, ValueError) as exc:
        _fail(str(exc))
    typer.echo(str(path))


@app.command("serve")
def serve(
    host: Annotated[str, typer.Option(help="Bind address.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="Port.")] = 8000,
    workers: Annotated[int, typer.Option(help="Gateway processes (Celery mode only).")] = 1,
) -> None:
    """Run the HTTP gateway (uvicorn). Celery mode when GROW2_BROKER_URL is set, else embedded."""
    import uvicorn

    uvicorn.run("services.gateway.app:create_app", factory=True, host=host, port=port, workers=workers)


@app.command("worker")
def worker(
    queues: Annotated[
        str,
        typer.Option(
            help="Comma-separated queues: reasoner, segmenter, reconstructor, grounder, planner, simulator."
        ),
    ],
    pool: Annotated[str, typer.Option(help="Celery pool: solo (default), prefork or threads.")] = "solo",
    concurrency: Annotated[int, typer.Option(help="Processes or threads (prefork/threads pools).")] = 1,
    name: Annotated[str | None, typer.Option(help="Worker node name (default grow2-<queues>@host).")] = None,
    loglevel: Annotated[str, typer.Option(help="Celery log level.")] = "INFO",
) -> None:
    """Run a Celery worker for some queues: loads their models first, then heartbeats per queue."""
    from celery import signals

    from services.common.memory import trim_heap
    from services.common.settings import get_settings
    from services.pipeline.celery_exec import Heartbeat, worker_app
    from services.pipeline.graph import QUEUES

    qs = [q.strip() for q in queues.split(",") if q.strip()]
    bad = [q for q in qs if q not in QUEUES]
    if not qs or bad:
        _fail(f"unknown queue(s) {bad or queues!r}; choose from {', '.join(QUEUES)}")
    if pool not in ("solo", "prefork", "threads"):
        _fail(f"unknown pool {pool!r} (solo, prefork or threads)")
    settings = get_settings()
    if not settings.broker_url:
        _fail("GROW2_BROKER_URL is not set: a worker needs a broker (embedded mode runs no workers)")
    try:
        celery, _ctx, store, info = worker_app(settings, qs)
    except Grow2Error as exc:
        _fail(str(exc))
    beat = Heartbeat(store, qs, {**info, "pool": pool})

    @signals.worker_ready.connect(weak=False)
    def _ready(**_: object) -> None:
        beat.beat()
        beat.start()

    @signals.worker_shutdown.connect(weak=False)
    def _down(**_: object) -> None:
        beat.stop()

    @signals.task_postrun.connect(weak=False)
    def _trim(**_: object) -> None:  # freed heap goes back to the OS (services.common.memory)
        trim_heap(settings.trim_interval)

    node = name or f"grow2-{'-'.join(qs)}@%h"
    celery.worker_main(
        [
            "worker",
            "-Q",
            ",".join(qs),
            "-P",
            pool,
            "-c",
            str(concurrency),
            "-n",
            node,
            f"--loglevel={loglevel}",
            "--without-gossip",
            "--without-mingle",
            "--without-heartbeat",
        ]
    )


@app.command("healthcheck")
def healthcheck(
    queue: Annotated[str | None, typer.Option(help="Exit 0 only if this queue has a live worker.")] = None,
    url: Annotated[
        str | None, typer.Option(help="Or: exit 0 only if this gateway's /healthz answers.")
    ] = None,
) -> None:
    """Container healthcheck for workers (heartbeat in Redis) or the gateway (HTTP)."""
    if url:
        import httpx

        try:
            ok = httpx.get(url.rstrip("/") + "/healthz", timeout=5).status_code == 200
        except httpx.HTTPError:
            ok = False
        raise typer.Exit(0 if ok else 1)
    from services.common.jobs import RedisJobStore
    from services.common.settings import get_settings

    s = get_settings()
    if not s.broker_url or not queue:
        _fail("give --url, or --queue with GROW2_BROKER_URL set")
    store = RedisJobStore(s.broker_url)
    n = len(store.workers().get(queue, [])) if store.ping() else 0
    typer.echo(f"{queue}: {n} live worker(s)")
    raise typer.Exit(0 if n else 1)


@app.command("openapi")
def openapi_cmd(
    out: Annotated[Path | None, typer.Option(help="Write here instead of stdout.")] = None,
) -> None:
    """Print (or write) the gateway's OpenAPI document as JSON."""
    from services.gateway.app import openapi_document

    text = json.dumps(openapi_document(), indent=2, sort_keys=True) + "\n"
    if out is None:
        typer.echo(text, nl=False)
    else:
        out.write_text(text)


@app.command("ground")
def ground(
    out: Annotated[Path, typer.Option(help="Write result.json here.")] = Path("out/result.json"),
    rgb: Annotated[Path | None, typer.Option(help="RGB image (PNG/JPEG).")] = None,
    depth: Annotated[Path | None, typer.Option(help="Depth: 16-bit PNG in mm or .npy in m.")] = None,
    intrinsics: Annotated[
        str | None, typer.Option(help="JSON or a JSON file: {fx, fy, cx, cy, width, height}.")
    ] = None,
    instruction: Annotated[str | None, typer.Option(help="The instruction, e.g. 'cut the cake'.")] = None,
    pose: Annotated[str | None, typer.Option(help="T_world_camera as JSON 4×4 or a JSON file.")] = None,
    objects: Annotated[
        Path | None,
        typer.Option(
            help="Your own objects: a JSON file, a list of {name, mask, parts?}; mask = a PNG file path "
            "(relative to the JSON file; non-zero = object) or RLE. Then no VLM or SAM3 is needed."
        ),
    ] = None,
    robot: Annotated[
        str | None,
        typer.Option(
            help="The robot's state as JSON or a JSON file: {joints: [7 rad], gripper_width, table: z m or "
            "'estimate'} (default: home, table at z = 0)."
        ),
    ] = None,
    task_type: Annotated[
        str | None, typer.Option(help="The task when the instruction leaves it open (pound, cut, scoop, …).")
    ] = None,
    view: Annotated[
        Path | None, typer.Option(help="Also write the job viewer page here (view.html).")
    ] = None,
    rerun: Annotated[
        Path | None, typer.Option(help="Also write a Rerun recording here (job.rrd; needs grow2[rerun]).")
    ] = None,
    task: Annotated[str | None, typer.Option(help="Or a scene-kit scene: its task type.")] = None,
    seed: Annotated[int, typer.Option(help="Scene-kit seed (with --task).")] = 0,
    occlusion: Annotated[float, typer.Option(help="Scene-kit occlusion (with --task).")] = 0.0,
    plan: Annotated[bool, typer.Option(help="Plan a Panda trajectory.")] = True,
    views: Annotated[int, typer.Option(help="Views per object.")] = 8,
    server: Annotated[
        str | None, typer.Option(help="Gateway URL; default: run in-process (embedded).")
    ] = None,
    api_key: Annotated[
        str | None, typer.Option(envvar="GROW2_API_KEY", help="Bearer key for --server.")
    ] = None,
) -> None:
    """Ground one request (RGB-D files or a scene-kit scene) with a progress bar fed by the job's events."""
    from rich.progress import Progress

    from services.pipeline.graph import STAGES

    def load_json(text: str | None, what: str):
        if text is None:
            return None
        try:
            return json.loads(Path(text).read_text() if Path(text).is_file() else text)
        except (OSError, ValueError) as exc:
            _fail(f"invalid {what}: {exc}")

    options = {"plan": plan, "n_views": views}
    if task is not None:
        body = {"scene": {"task": task, "seed": seed, "occlusion": occlusion}, "options": options}
        if instruction:
            body["instruction"] = instruction
    else:
        if not (rgb and depth and intrinsics and instruction):
            _fail("give --rgb, --depth, --intrinsics and --instruction (or --task for a scene-kit scene)")
        import base64

        for p in (rgb, depth):
            if not p.is_file():
                _fail(f"{p} does not exist")
        body = {
            "observation": {
                "rgb": base64.b64encode(rgb.read_bytes()).decode(),
                "depth": base64.b64encode(depth.read_bytes()).decode(),
                "intrinsics": load_json(intrinsics, "intrinsics"),
                "T_world_camera": camera_pose(load_json(pose, "pose")),
                **({} if objects is None else {"objects": load_objects(objects)}),
            },
            "instruction": instruction,
            "options": options,
        }
    if robot is not None:
        body["robot"] = load_json(robot, "robot")
    if task_type is not None:
        body["task_type"] = task_type
    from services.client import ClientError, Grow2Client

    if server is None:
        from fastapi.testclient import TestClient

        from services.common.settings import Settings
        from services.gateway.app import create_app

        client = Grow2Client(http=TestClient(create_app(Settings(broker_url=None))))
    else:
        client = Grow2Client(server, api_key=api_key)
    try:
        job = client.submit(body)
        names = [s.name for s in STAGES]
        with Progress(transient=False) as bar:
            t = bar.add_task("queued", total=len(names))
            for ev in client.events(job.id):
                if ev.type == "stage_start":
                    bar.update(t, description=ev.stage)
                elif ev.type == "stage_end" and ev.item is None:
                    bar.update(t, completed=names.index(ev.stage) + 1)
                elif ev.type == "stage_end":
                    bar.update(t, description=f"{ev.stage} ({ev.item})")
                elif ev.type == "job" and ev.status in FINAL:
                    bar.update(t, completed=len(names), description=ev.status)
        job = client.wait(job.id, timeout=5)
        extras = {
            p: f()
            for p, f in (
                (view, lambda: client.view(job.id).encode()),
                (rerun, lambda: client.recording(job.id)),
            )
            if p
        }
    except ClientError as exc:
        _fail(str(exc))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(job.model_dump_json(indent=1) + "\n")
    for p, data in extras.items():
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    from services.pipeline.report import plan_verdict

    r = job.result
    s = r.selection
    typer.echo(
        f"tool {s.tool} (grasp {s.grasp_part}, act {s.function_part}), target {s.target} ({s.target_part}); "
        f"regions {list(r.regions)}; plan {plan_verdict(r.plan, plan)} -> {out}"
    )


def camera_pose(value):
    """A pose file's content: a 4×4 list, or the scene kit's ``camera_pose.json`` ({"T_world_camera": …})."""
    if isinstance(value, dict) and "T_world_camera" in value:
        return value["T_world_camera"]
    return value


def load_objects(path: Path) -> list[dict]:
    """``--objects`` JSON → ``observation.objects`` (mask files read and base64-encoded)."""
    import base64

    try:
        items = json.loads(path.read_text())
    except FileNotFoundError:
        _fail(f"no such file: {path}")
    except (OSError, ValueError) as exc:
        _fail(f"invalid objects file {path}: {exc}")
    if not isinstance(items, list):
        _fail(f"invalid objects file {path}: expected a JSON list of {{name, mask}}")
    out = []
    for i, o in enumerate(items):
        if not isinstance(o, dict) or "mask" not in o:
            _fail(f"invalid objects file {path}: item {i} needs a name and a mask")
        mask = o["mask"]
        if isinstance(mask, str) and not mask.startswith("iVBOR"):  # a file path, not base64 PNG
            f = (path.parent / mask) if not Path(mask).is_absolute() else Path(mask)
            if not f.is_file():
                _fail(f"no such file: {f} (objects[{i}].mask)")
            mask = base64.b64encode(f.read_bytes()).decode()
        out.append({**o, "mask": mask})
    return out


@app.command("demo")
def demo(
    out: Annotated[Path, typer.Option(help="Folder for result.json, overlay.png and view.html.")] = Path(
        "out/demo"
    ),
    task: Annotated[str, typer.Option(help="Task of the bundled scene-kit scene.")] = "pound",
    seed: Annotated[int, typer.Option(help="Scene seed.")] = 2,
    reconstructor: Annotated[str, typer.Option(help="classical (default) or oracle.")] = "classical",
    plan: Annotated[bool, typer.Option(help="Plan a Panda trajectory.")] = True,
    rerun: Annotated[
        bool, typer.Option(help="Also write job.rrd, a Rerun recording (needs grow2[rerun]).")
    ] = False,
) -> None:
    """Run the whole pipeline in embedded mode (the same stage graph, in-process) on a scene-kit scene and
    write result.json, overlay.png, view.html and the scene folder."""
    from services.common.schemas import GroundRequest
    from services.common.settings import Settings
    from services.pipeline.report import arrays_from_artifacts, overlay_png, plan_verdict
    from services.pipeline.runner import context_for, run_embedded
    from services.pipeline.viewer import write_viewer
    from services.simulator.io import write_scene
    from services.simulator.scene import sample_scene

    if reconstructor not in ("classical", "oracle"):
        _fail(f"unknown reconstructor {reconstructor!r} (classical or oracle)")
    try:
        scene = sample_scene(task, seed, occlusion=0.3)
    except Grow2Error as exc:
        _fail(str(exc))
    out.mkdir(parents=True, exist_ok=True)
    write_scene(scene, out / "scene", overwrite=True)
    ctx = context_for(Settings(broker_url=None, artifacts_dir=out / "artifacts"))
    request = GroundRequest(
        scene={"task": task, "seed": seed, "occlusion": 0.3},
        options={"reconstructor": reconstructor, "plan": plan, "n_views": 8},
    )
    job = run_embedded(ctx, request.record(), "demo")
    if job["status"] != "succeeded":
        _fail(f"the job {job['status']}: {job['error']}")
    result = job["result"]
    (out / "result.json").write_text(json.dumps(result, indent=1) + "\n")
    figures = {**result, "_arrays": arrays_from_artifacts(result, ctx.artifacts)}
    overlay_png(figures, out / "overlay.png")
    write_viewer(result, ctx.artifacts, out / "view.html")
    if rerun:
        from services.pipeline import rerun_export

        if not rerun_export.available():
            _fail("--rerun needs rerun-sdk: pip install 'grow2[rerun]'")
        rerun_export.write_rrd(
            result, lambda i: ctx.artifacts.get(i)[0], ctx.artifacts.get_arrays, out / "job.rrd"
        )
    sel = result["selection"]
    typer.echo(
        f"{result['instruction']!r}: tool {sel['tool']} ({sel['grasp_part']} / {sel['function_part']}), "
        f"target {sel['target']} ({sel['target_part']}); regions {sorted(result['regions'])}; "
        f"plan {plan_verdict(result.get('plan'), plan)} -> {out}"
    )


if __name__ == "__main__":  # pragma: no cover
    app()
