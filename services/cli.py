"""The ``grow2`` command line."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from pydantic import ValidationError

from services.common.errors import Grow2Error

app = typer.Typer(help="GROW² — open-world affordance grounding for robot tool use.", no_args_is_help=True)
scene_app = typer.Typer(
    help="The scene kit: sample and inspect synthetic tabletop scenes.", no_args_is_help=True
)
app.add_typer(scene_app, name="scene")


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
) -> None:
    """Run the HTTP gateway (uvicorn); embedded mode until a broker is configured."""
    import uvicorn

    uvicorn.run("services.gateway.app:app", host=host, port=port)


@app.command("openapi")
def openapi_cmd(
    out: Annotated[Path | None, typer.Option(help="Write here instead of stdout.")] = None,
) -> None:
    """Print (or write) the gateway's OpenAPI document as JSON."""
    from services.gateway.app import create_app

    text = json.dumps(create_app().openapi(), indent=2, sort_keys=True) + "\n"
    if out is None:
        typer.echo(text, nl=False)
    else:
        out.write_text(text)


@app.command("demo")
def demo(
    out: Annotated[Path, typer.Option(help="Folder for result.json, overlay.png and view.html.")] = Path(
        "out/demo"
    ),
    task: Annotated[str, typer.Option(help="Task of the bundled scene-kit scene.")] = "pound",
    seed: Annotated[int, typer.Option(help="Scene seed.")] = 2,
    reconstructor: Annotated[str, typer.Option(help="classical (default) or oracle.")] = "classical",
    plan: Annotated[bool, typer.Option(help="Plan a Panda trajectory.")] = True,
) -> None:
    """Run the whole pipeline in embedded mode on a scene-kit scene and write its result and figures."""
    import json as _json

    from services.pipeline.embedded import ground_scene
    from services.pipeline.report import html_view, overlay_png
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
    result = ground_scene(scene, reconstructor=reconstructor, plan=plan)
    overlay_png(result, out / "overlay.png")
    html_view(result, out / "view.html")
    result.pop("_arrays")
    (out / "result.json").write_text(_json.dumps(result, indent=1, default=float) + "\n")
    sel = result["selection"]
    ok = result.get("plan", {}).get("success")
    typer.echo(
        f"{scene.instruction!r}: tool {sel['tool']} ({sel['grasp_part']} / {sel['function_part']}), "
        f"target {sel['target']} ({sel['target_part']}); regions {sorted(result['regions'])}; "
        f"plan {'ok' if ok else 'none' if ok is None else 'failed'} -> {out}"
    )


if __name__ == "__main__":  # pragma: no cover
    app()
