"""The ``episode`` stage of benchmark jobs (``POST /v1/benchmarks``; ``services.pipeline.benchmark`` plans
and collects them): one ``oracle``, ``random-tool`` or ``icp-oneshot`` episode of the physics benchmark,
planned and executed in SAPIEN on the ``simulator`` queue. Its output is the episode record
(``services.common.episodes``), which is also the job's result.
"""

from __future__ import annotations

from services.benchmarks.sim import direct_episode, scene_of
from services.common.episodes import DIRECT_METHODS
from services.common.errors import InvalidInputError
from services.common.stage_io import State
from services.simulator.physics.tasks import TaskThresholds


def episode(ctx, state: State, item: str | None) -> dict:
    """The ``episode`` stage (simulator queue): one direct-method episode, planned and executed here; key
    frames become a PNG strip and a GIF in the artifact store."""
    spec = state.request["episode"]
    if spec["method"] not in DIRECT_METHODS:
        raise InvalidInputError(
            "episode.method", f"{spec['method']!r} is not one of {', '.join(DIRECT_METHODS)}"
        )
    scene = scene_of(spec["task"], int(spec["seed"]))
    rec = direct_episode(
        spec["method"],
        scene,
        spec["tool"],
        spec["mode"],
        int(spec["trial"]),
        float(spec["plan_timeout"]),
        TaskThresholds(),
        bool(spec.get("picture")),
    )
    frames = rec.pop("key_frames", None)
    if frames:
        import tempfile
        from pathlib import Path

        from services.simulator.physics.pictures import episode_pictures

        with tempfile.TemporaryDirectory(prefix="grow2-episode-") as d:
            png, gif = episode_pictures(scene, frames, Path(d) / "episode")
            rec["pictures"] = {
                "png": ctx.artifacts.put(png.read_bytes(), "image/png"),
                "gif": ctx.artifacts.put(gif.read_bytes(), "image/gif"),
            }
    return rec


def result(ctx, state: State, events: list[dict]) -> dict:
    """An episode job's result: the ``episode`` stage's record."""
    return dict(state.out("episode"))
