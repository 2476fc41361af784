"""Scene folders: write atomically, read back.

Layout of a scene folder (all frames and units as in docs/architecture.md, "Conventions"):

- ``rgb.png``: H×W×3 uint8 colour image.
- ``depth.png``: H×W uint16 z-depth in millimetres, 0 = missing.
- ``intrinsics.json``: ``{fx, fy, cx, cy, width, height}`` in pixels (pixel centres at integers).
- ``camera_pose.json``: ``{"T_world_camera": 4×4 row-major}`` (OpenCV camera axes).
- ``instruction.txt``: the instruction, one line.
- ``instance.png``: H×W uint8, 0 = table/background, otherwise the object's ``instance_id``.
- ``parts.png``: H×W uint16, 0 = none, otherwise a global ``part_id`` listed in ``scene.json``.
- ``scene.json``: task, seed, objects (category, role, pose, parts with ids and hints, physical hints,
  visible fraction), the target and its function part, the acceptable tool choices, table, robot, camera.
- ``meshes/NN_<category>.ply``: each object's mesh in its object frame (apply ``T_world_object``), binary
  PLY with per-vertex ``red green blue`` and a per-face ``part`` (uint8) index into the object's part list;
  the header comment ``parts: a,b,c`` names them.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image
from plyfile import PlyData, PlyElement

from services.common.camera import Intrinsics
from services.simulator.objects import get_category
from services.simulator.scene import Scene
from services.simulator.shapes import PartMesh
from services.simulator.task_table import get_task

FORMAT_VERSION = 1


def write_part_mesh(mesh: PartMesh, path: Path) -> None:
    """Binary PLY with vertex colours and a per-face ``part`` index (see module docstring)."""
    v = np.empty(
        len(mesh.vertices),
        dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")],
    )
    v["x"], v["y"], v["z"] = mesh.vertices.T.astype(np.float32)
    rgb = np.clip(np.round(mesh.vertex_colors * 255), 0, 255).astype(np.uint8)
    v["red"], v["green"], v["blue"] = rgb.T
    f = np.empty(len(mesh.faces), dtype=[("vertex_indices", "i4", (3,)), ("part", "u1")])
    f["vertex_indices"] = mesh.faces.astype(np.int32)
    f["part"] = mesh.face_part.astype(np.uint8)
    ply = PlyData(
        [PlyElement.describe(v, "vertex"), PlyElement.describe(f, "face")],
        comments=[f"category: {mesh.category}", "parts: " + ",".join(mesh.part_names)],
    )
    ply.write(str(path))


def read_part_mesh(path: str | Path) -> PartMesh:
    """Inverse of :func:`write_part_mesh` (vertices come back as float32 precision)."""
    ply = PlyData.read(str(path))
    meta = dict(c.split(": ", 1) for c in ply.comments if ": " in c)
    v, f = ply["vertex"].data, ply["face"].data
    verts = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    colors = np.stack([v["red"], v["green"], v["blue"]], axis=1).astype(np.float64) / 255.0
    faces = np.stack(f["vertex_indices"]).astype(np.int64)
    return PartMesh(
        meta.get("category", ""), verts, faces, f["part"].astype(np.int64), meta["parts"].split(","), colors
    )


def _dump(obj: object, path: Path) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def scene_record(scene: Scene) -> dict:
    """The ``scene.json`` content."""
    spec = get_task(scene.task)
    c = scene.config
    objects = []
    for o in scene.objects:
        cat = get_category(o.category)
        areas = o.mesh.part_areas()
        vol = float(abs(o.mesh.to_trimesh().volume)) if o.mesh.to_trimesh().is_volume else None
        objects.append(
            {
                "instance_id": o.instance_id,
                "name": o.category,
                "category": o.category,
                "role": o.role,
                "seed": o.seed,
                "T_world_object": np.round(o.T_world_object, 9).tolist(),
                "mesh": f"meshes/{o.instance_id:02d}_{o.category.replace(' ', '_')}.ply",
                "extents": np.round(o.mesh.extents, 6).tolist(),
                "parts": [
                    {
                        "name": n,
                        "part_id": pid,
                        "local_index": i,
                        "area": round(float(areas[i]), 8),
                        "faces": int((o.mesh.face_part == i).sum()),
                        "hints": cat.parts[i].hints(),
                    }
                    for i, (n, pid) in enumerate(zip(o.mesh.part_names, o.part_ids, strict=True))
                ],
                "physical": {
                    "material": cat.material,
                    "density": cat.density,
                    "mass": round(vol * cat.density, 5) if vol else None,
                },
                "visible_fraction": round(o.visible_fraction, 6),
                "visible_pixels": o.visible_pixels,
            }
        )
    tgt = scene.target
    return {
        "format_version": FORMAT_VERSION,
        "task": scene.task,
        "seed": scene.seed,
        "instruction": scene.instruction,
        "instruction_template": scene.template_index,
        "held_out_paraphrase": scene.held_out_paraphrase,
        "objects": objects,
        "target": {
            "object_id": tgt.instance_id,
            "category": tgt.category,
            "function_part": spec.targets[tgt.category],
        },
        "acceptable_tools": scene.acceptable_tools(),
        "occlusion": {k: (round(v, 6) if isinstance(v, float) else v) for k, v in scene.occlusion.items()},
        "table": {
            "height": 0.0,
            "x_range": list(c.table_x),
            "y_range": list(c.table_y),
            "thickness": c.table_thickness,
        },
        "robot": {
            "model": "franka_panda",
            "T_world_base": np.eye(4).tolist(),
            "workspace": {"reach": list(c.reach), "max_bearing_deg": c.max_bearing_deg},
        },
        "camera": {
            "intrinsics": scene.intrinsics.model_dump(),
            "T_world_camera": np.round(scene.T_world_camera, 9).tolist(),
        },
    }


def write_scene(scene: Scene, out: str | Path, overwrite: bool = False) -> Path:
    """Render and write ``scene`` into folder ``out`` atomically: on any error nothing is left behind."""
    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} already exists (use overwrite)")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        obs = scene.render()
        Image.fromarray(obs.rgb[0]).save(tmp / "rgb.png")
        depth_mm = np.clip(np.round(obs.depth[0] * 1000.0), 0, 65535).astype(np.uint16)
        Image.fromarray(depth_mm).save(tmp / "depth.png")
        Image.fromarray(obs.instance[0].astype(np.uint8)).save(tmp / "instance.png")
        Image.fromarray(obs.part[0].astype(np.uint16)).save(tmp / "parts.png")
        _dump(scene.intrinsics.model_dump(), tmp / "intrinsics.json")
        _dump({"T_world_camera": np.round(scene.T_world_camera, 9).tolist()}, tmp / "camera_pose.json")
        (tmp / "instruction.txt").write_text(scene.instruction + "\n")
        rec = scene_record(scene)
        (tmp / "meshes").mkdir()
        for o, r in zip(scene.objects, rec["objects"], strict=True):
            write_part_mesh(o.mesh, tmp / r["mesh"])
        _dump(rec, tmp / "scene.json")
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def load_images(folder: str | Path) -> dict[str, np.ndarray]:
    """rgb (H, W, 3) uint8, depth (H, W) float32 metres (0 = missing), instance, parts."""
    folder = Path(folder)
    return {
        "rgb": np.asarray(Image.open(folder / "rgb.png").convert("RGB")),
        "depth": np.asarray(Image.open(folder / "depth.png"), dtype=np.float32) / 1000.0,
        "instance": np.asarray(Image.open(folder / "instance.png")),
        "parts": np.asarray(Image.open(folder / "parts.png")).astype(np.int32),
    }


def load_record(folder: str | Path) -> tuple[dict, Intrinsics]:
    """``scene.json`` and the intrinsics of a scene folder."""
    folder = Path(folder)
    if not (folder / "scene.json").is_file():
        raise FileNotFoundError(f"{folder} is not a scene folder (no scene.json)")
    rec = json.loads((folder / "scene.json").read_text())
    return rec, Intrinsics(**json.loads((folder / "intrinsics.json").read_text()))
