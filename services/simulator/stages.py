"""The simulator service's pipeline stage: ``observe`` renders (or reads) a scene-kit scene.

Its output is the observation (RGB, depth, intrinsics, camera pose as artifacts) and the scene's ground truth
for the oracle backends (label images, object meshes in the camera frame with part labels), so no other
service needs the scene kit.
"""

from __future__ import annotations

import io
import tarfile
import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from services.common.camera import invert, transform_points
from services.common.errors import InvalidInputError
from services.common.images import png_bytes
from services.common.stage_io import (
    ObservationRecord,
    ObserveOut,
    PlanOut,
    SceneTruthRecord,
    SelectOut,
    SimulateOut,
    State,
    TruthObject,
)
from services.simulator.scene import Scene, sample_scene


def warm(ctx) -> str:
    """Nothing to load (scenes are sampled per request); the label says whether physics is available."""
    caps = capabilities()
    return "scene kit + SAPIEN physics" if caps["physics"] else "scene kit (no physics: sapien not installed)"


def capabilities() -> dict[str, bool]:
    """``physics``: SAPIEN is installed, so the ``simulate`` and benchmark ``episode`` stages can run."""
    import importlib.util

    return {"physics": importlib.util.find_spec("sapien") is not None}


@lru_cache(maxsize=16)
def cached_scene(
    task: str,
    seed: int,
    occlusion: float,
    candidates: int | None = None,
    acceptable: int | None = None,
    distractors: int | None = None,
) -> Scene:
    """Scene sampling is deterministic, so a worker keeps the last few."""
    return sample_scene(
        task,
        seed,
        occlusion=occlusion,
        n_candidates=candidates,
        n_distractors=distractors,
        n_acceptable=acceptable,
    )


def _from_folder(ctx, ref: dict) -> dict:
    """A scene folder packed as a tar artifact (archive batches): images, record and meshes."""
    from services.simulator.io import load_images, load_record, read_part_mesh

    data, _ = ctx.artifacts.get(ref["archive"])
    with tempfile.TemporaryDirectory() as tmp:
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            tar.extractall(tmp, filter="data")
        folder = Path(tmp)
        rec, K = load_record(folder)
        img = load_images(folder)
        T_wc = np.asarray(rec["camera"]["T_world_camera"], dtype=np.float64)
        objects = []
        for o in rec["objects"]:
            mesh = read_part_mesh(folder / o["mesh"])
            objects.append((o, mesh, np.asarray(o["T_world_object"], dtype=np.float64)))
        instruction = (folder / "instruction.txt").read_text().strip()
    return {
        "rgb": img["rgb"],
        "depth": img["depth"],
        "instance": img["instance"].astype(np.int32),
        "part": img["parts"].astype(np.int32),
        "K": K,
        "T_wc": T_wc,
        "objects": [
            (o["instance_id"], o["category"], mesh, T_wo, [p["part_id"] for p in o["parts"]])
            for o, mesh, T_wo in objects
        ],
        "instruction": instruction,
        "answer_key": {
            "task": rec["task"],
            "acceptable_tools": [a["category"] for a in rec["acceptable_tools"]],
        },
    }


def _from_sample(ref: dict) -> dict:
    scene = cached_scene(
        ref["task"],
        int(ref.get("seed", 0)),
        float(ref.get("occlusion", 0.0)),
        ref.get("candidates"),
        ref.get("acceptable"),
        ref.get("distractors"),
    )
    obs = scene.render()
    return {
        "rgb": obs.rgb[0],
        "depth": obs.depth[0],
        "instance": obs.instance[0].astype(np.int32),
        "part": obs.part[0].astype(np.int32),
        "K": scene.intrinsics,
        "T_wc": scene.T_world_camera,
        "objects": [(o.instance_id, o.category, o.mesh, o.T_world_object, o.part_ids) for o in scene.objects],
        "instruction": scene.instruction,
        "answer_key": {
            "task": scene.task,
            "acceptable_tools": [a["category"] for a in scene.acceptable_tools()],
        },
    }


def observe(ctx, state: State, item: str | None) -> dict:
    """Scene ref → observation + ground truth (artifact ids). Frames: meshes in the camera frame."""
    ref = state.request["scene"]
    s = _from_folder(ctx, ref) if "archive" in ref else _from_sample(ref)
    if not s["objects"]:
        raise InvalidInputError("scene", "the scene has no objects")
    T_cw = invert(s["T_wc"])
    arrays = ctx.artifacts.put_arrays(rgb=s["rgb"], depth=s["depth"].astype(np.float32))
    labels = ctx.artifacts.put_arrays(instance=s["instance"], part=s["part"])
    meshes, objects = {}, []
    for k, (iid, name, mesh, T_wo, part_ids) in enumerate(s["objects"]):
        meshes[f"v{k}"] = transform_points(T_cw @ T_wo, mesh.vertices)
        meshes[f"f{k}"] = mesh.faces
        meshes[f"p{k}"] = mesh.face_part
        objects.append(
            {
                "instance_id": int(iid),
                "name": name,
                "parts": list(mesh.part_names),
                "part_ids": list(part_ids),
            }
        )
    return ObserveOut(
        observation=ObservationRecord(
            arrays=arrays,
            rgb_png=ctx.artifacts.put(png_bytes(s["rgb"]), "image/png"),
            intrinsics=s["K"].model_dump(),
            T_world_camera=s["T_wc"].tolist(),
        ),
        instruction=s["instruction"],
        answer_key=s["answer_key"],
        truth=SceneTruthRecord(
            labels=labels,
            meshes=ctx.artifacts.put_arrays(**meshes),
            objects=[TruthObject(**o) for o in objects],
        ),
    ).dump()


def simulate(ctx, state: State, item: str | None) -> dict:
    """The plan executed in SAPIEN physics on the scene it was made for, and the task checked
    (``options.simulate``; scene-kit scenes only: physics needs the true objects)."""
    from services.simulator.physics.episode import failed_episode, run_episode
    from services.simulator.task_table import get_task

    mode = str(state.options.get("simulate_mode", "attached"))
    ref = state.request.get("scene") or {}
    sel = SelectOut.of(state).selection
    plan = (PlanOut.maybe(state) or PlanOut(plan=None)).plan
    task = ref.get("task", sel.task_type)
    if not ref or "archive" in ref:
        why = (
            "physics needs a sampled scene-kit scene (uploaded images and archived folders are not simulated)"
        )
        return SimulateOut(simulation=failed_episode(task, mode, "simulate", why), warnings=[why]).dump()
    if not plan or not plan.get("success"):
        why = (plan or {}).get("failure") or "no plan"
        return SimulateOut(simulation=failed_episode(task, mode, "plan", why)).dump()
    scene = cached_scene(
        ref["task"],
        int(ref.get("seed", 0)),
        float(ref.get("occlusion", 0.0)),
        ref.get("candidates"),
        ref.get("acceptable"),
        ref.get("distractors"),
    )
    target_part = get_task(scene.task).targets.get(scene.target.category, sel.target_part)
    rec = run_episode(
        scene, plan, sel.tool, sel.target, sel.function_part, sel.grasp_part, target_part, mode=mode
    )
    return SimulateOut(simulation=rec).dump()
