"""``grow2 eval`` (AGD20K and PIAD scoring of any method's predictions) and ``grow2 bench`` (benchmarks
that run this system's jobs)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

eval_app = typer.Typer(help="Score affordance predictions: AGD20K (2D) and PIAD (3D).", no_args_is_help=True)
bench_app = typer.Typer(help="Benchmarks that run this system's jobs.", no_args_is_help=True)


def _fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=2)


def _emit(
    title: str, overall: dict, per: dict, metrics: list[str], json_out: Path | None, digits: int
) -> None:
    from services.evaluation.report import table, write_json

    typer.echo(f"{title}\n")
    typer.echo(table({"all": overall}, metrics, "", digits))
    if per:
        typer.echo(table(per, metrics, "affordance", digits))
    if json_out is not None:
        write_json(json_out, {**{m: overall[m] for m in metrics}, "per_affordance": per})
        typer.echo(f"-> {json_out}")


@eval_app.command("agd20k")
def eval_agd20k(
    data: Annotated[
        Path, typer.Option(help="AGD20K root: DATA/{Seen,Unseen}/testset/GT/{affordance}/{object}/*.png")
    ],
    pred: Annotated[Path, typer.Option(help="Predictions mirroring GT: PRED/{affordance}/{object}/NAME.png")],
    split: Annotated[str, typer.Option(help="Seen or Unseen.")] = "Unseen",
    native: Annotated[
        bool, typer.Option(help="Score at the ground truth's size instead of 224 × 224.")
    ] = False,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Write {KLD, SIM, NSS, per_affordance}.")
    ] = None,
) -> None:
    """KLD, SIM and NSS as the Cross-View-AG / LOCATE evaluation computes them."""
    from services.common.errors import Grow2Error
    from services.evaluation.datasets import evaluate_agd20k

    try:
        res = evaluate_agd20k(data, pred, split, native)
        overall = res.overall()
    except Grow2Error as exc:
        _fail(str(exc))
    size = "native size" if native else "224 × 224"
    title = f"AGD20K {split} test split: {len(res.per_image)} images ({size})"
    _emit(title, overall, res.per_affordance(), ["KLD", "SIM", "NSS"], json_out, 3)


@eval_app.command("piad")
def eval_piad(
    pred: Annotated[Path, typer.Option(help="Predictions .npy (samples, points) in [0, 1].")],
    data: Annotated[
        Path | None, typer.Option(help="PIAD setting folder with Img_Test.txt and Point_Test.txt.")
    ] = None,
    gt: Annotated[
        Path | None, typer.Option(help="Or: ground truth .npy (samples, points) in [0, 1].")
    ] = None,
    affordances: Annotated[
        Path | None, typer.Option(help="With --gt: JSON list naming each row's affordance.")
    ] = None,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Write {aIoU, AUC, SIM, MAE, per_affordance}.")
    ] = None,
) -> None:
    """aIoU, AUC (both × 100), SIM and MAE as the IAGNet evaluation computes them."""
    from services.common.errors import Grow2Error
    from services.evaluation.datasets import evaluate_piad, evaluate_piad_arrays

    if (data is None) == (gt is None):
        _fail("give --data (a PIAD setting folder) or --gt (a ground-truth array), not both")
    if affordances is not None and gt is None:
        _fail("--affordances goes with --gt (a PIAD folder names its own)")
    try:
        res = evaluate_piad(data, pred) if data is not None else evaluate_piad_arrays(pred, gt, affordances)
        overall = res.overall()
    except Grow2Error as exc:
        _fail(str(exc))
    title = f"PIAD: {len(res.samples)} samples"
    _emit(title, overall, res.per_affordance(), ["aIoU", "AUC", "SIM", "MAE"], json_out, 3)


@bench_app.command("grounding-2d")
def bench_grounding_2d(
    out: Annotated[Path, typer.Option(help="Folder for episodes.jsonl, results.json, table.md, chart.png.")],
    tasks: Annotated[str, typer.Option(help="'all' or comma-separated task types.")] = "all",
    scenes: Annotated[int, typer.Option(help="Scenes per task type.")] = 20,
    first_seed: Annotated[int, typer.Option(help="First scene seed.")] = 0,
    occlusion: Annotated[float, typer.Option(help="Occlusion of a key object, 0–0.9.")] = 0.0,
    reasoner: Annotated[str | None, typer.Option(help="REASONER_BACKEND for this run.")] = None,
    segmenter: Annotated[str | None, typer.Option(help="SEGMENTER_BACKEND for this run.")] = None,
    reconstructor: Annotated[
        str | None, typer.Option(help="Reconstructor: classical, oracle or sam3d.")
    ] = None,
    n_views: Annotated[int, typer.Option(help="Views per mesh.")] = 8,
) -> None:
    """The GROW2Bench-style benchmark on the scene kit: tool selection and tool-region IoU per task type
    (plus AGD20K- and PIAD-style metrics on the scene kit's own 2D and 3D ground truth). Backends come from
    the environment (REASONER_*, SEGMENTER_*, RECONSTRUCTOR_*; a remote VLM with REASONER_BACKEND=openai);
    the flags override the backend names. Resumable: scenes already in OUT/episodes.jsonl are not re-run."""
    from services.benchmarks.grounding2d import BenchSettings, run
    from services.common.errors import Grow2Error
    from services.common.vocab import SCENE_TASKS

    names = SCENE_TASKS if tasks == "all" else tuple(t.strip() for t in tasks.split(",") if t.strip())
    for env, value in (("REASONER_BACKEND", reasoner), ("SEGMENTER_BACKEND", segmenter)):
        if value is not None:
            os.environ[env] = value
    options = {"n_views": n_views} | ({"reconstructor": reconstructor} if reconstructor else {})
    try:
        cfg = BenchSettings(
            tasks=names, scenes=scenes, first_seed=first_seed, occlusion=occlusion, options=options
        )
    except ValueError as exc:
        _fail(str(exc))
    from rich.progress import Progress

    total = len(names) * scenes
    try:
        with Progress(transient=False) as bar:
            t = bar.add_task("scenes", total=total)
            summary = run(out, cfg, progress=lambda msg: bar.update(t, advance=1, description=msg[:60]))
    except (Grow2Error, RuntimeError) as exc:
        _fail(str(exc))
    typer.echo((out / "table.md").read_text())
    typer.echo(f"{summary['overall']['n']} scenes in {summary['seconds']} s -> {out}")


@bench_app.command("sim-scenes")
def bench_sim_scenes(
    out: Annotated[
        Path, typer.Option(help="The scene set to write (services/common/assets/scenes-v6.json).")
    ],
    scenes: Annotated[int, typer.Option(help="Admitted scenes per task.")] = 20,
    tasks: Annotated[str, typer.Option(help="'all' or comma-separated planned tasks.")] = "all",
    first_seed: Annotated[int, typer.Option(help="First seed tried.")] = 0,
    max_seeds: Annotated[int, typer.Option(help="Seeds tried per task at most.")] = 200,
    retry_rejected: Annotated[
        bool,
        typer.Option(
            help="Try the given tasks' rejected seeds again (after a planner or physics change that "
            "built_with does not record); admitted scenes stay."
        ),
    ] = False,
    recheck: Annotated[
        bool,
        typer.Option(
            help="Run the oracle again on the given tasks' admitted scenes first, on every acceptable tool "
            "(after a planner or physics change): the tools that succeed now are recorded, and a scene it no "
            "longer solves is dropped and its seat refilled from the next seeds."
        ),
    ] = False,
) -> None:
    """Build the physics benchmark's scene set: a scene is admitted when the oracle (ground-truth regions of
    an acceptable tool, the same planner) succeeds in physics; the tools that did are recorded."""
    from rich.progress import Progress

    from services.benchmarks.sim import build_scene_set
    from services.common.vocab import PLANNED_TASKS

    names = PLANNED_TASKS if tasks == "all" else tuple(t.strip() for t in tasks.split(",") if t.strip())
    bad = [t for t in names if t not in PLANNED_TASKS]
    if bad:
        _fail(f"unknown task(s) {bad}; one of {', '.join(PLANNED_TASKS)}")

    def say(msg: str) -> None:
        bar.update(t, description=msg[:60])
        bar.console.log(msg)

    with Progress(transient=False) as bar:
        t = bar.add_task("admitting", total=len(names) * scenes)
        doc = build_scene_set(
            out,
            names,
            scenes,
            first_seed,
            max_seeds,
            progress=say,
            retry_rejected=retry_rejected,
            recheck=recheck,
        )
    typer.echo(f"admitted {doc['admitted']} of tried {doc['tried']} in {doc['seconds']} s -> {out}")


@bench_app.command("sim")
def bench_sim(
    out: Annotated[Path, typer.Option(help="Folder for episodes.jsonl, results.json, table.md, chart.png.")],
    methods: Annotated[
        str, typer.Option(help="Comma-separated: oracle, random-tool, pipeline, single-view, icp-oneshot.")
    ] = "oracle",
    tasks: Annotated[str, typer.Option(help="'all' or comma-separated planned tasks.")] = "all",
    scenes: Annotated[int, typer.Option(help="Scenes per task (from the scene set).")] = 20,
    trials: Annotated[int, typer.Option(help="Trials (seeds) per scene.")] = 3,
    mode: Annotated[str, typer.Option(help="attached or physical.")] = "attached",
    scene_set: Annotated[
        Path | None, typer.Option(help="Scene set JSON (default services/common/assets/scenes-v6.json).")
    ] = None,
    reconstructor: Annotated[str | None, typer.Option(help="The pipeline's reconstructor.")] = None,
    keep_artifacts: Annotated[
        bool,
        typer.Option(
            help="Keep each pipeline episode's artifacts (masks, meshes, regions) under OUT/artifacts; by "
            "default they are removed once its record is written (up to ~120 MB an episode)."
        ),
    ] = False,
) -> None:
    """Run methods over the scene set in SAPIEN physics; resumable (finished episodes are not re-run)."""
    from rich.progress import Progress

    from services.benchmarks.sim import SCENE_SET, SimBenchSettings, run
    from services.common.errors import Grow2Error
    from services.common.vocab import PLANNED_TASKS

    names = PLANNED_TASKS if tasks == "all" else tuple(t.strip() for t in tasks.split(",") if t.strip())
    opts = {"reconstructor": reconstructor} if reconstructor else {}
    try:
        cfg = SimBenchSettings(
            tuple(m.strip() for m in methods.split(",") if m.strip()),
            names,
            scenes,
            trials,
            mode,
            options=opts,
            scene_set=scene_set or SCENE_SET,
            keep_artifacts=keep_artifacts,
        )
    except ValueError as exc:
        _fail(str(exc))
    total = len(cfg.methods) * len(names) * scenes * trials
    try:
        with Progress(transient=False) as bar:
            t = bar.add_task("episodes", total=total)
            summary = run(out, cfg, progress=lambda m: bar.update(t, advance=1, description=m[:60]))
    except Grow2Error as exc:
        _fail(str(exc))
    typer.echo((out / "table.md").read_text())
    typer.echo(f"{summary['seconds']} s; RSS {summary['rss_mb']} MB -> {out}")
