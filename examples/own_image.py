"""Ground and plan on your own RGB-D image with your own object masks, on a CPU (no VLM, no SAM3).

The request carries the objects itself (``observation.objects``: name + mask per object, from any
detector), so the embedded default needs no model to name or segment them; parts are cut from each
reconstructed mesh by the CPU geometric part segmenter. Here a scene-kit scene folder stands in for a
camera capture: only what a camera and a detector give is read (``rgb.png``, ``depth.png``,
``intrinsics.json``, ``camera_pose.json``, and one mask per object from ``instance.png`` with its name);
the answer key (parts, meshes, the task table) is never read.

    grow2 scene sample --task pound --seed 2 --out out/capture
    python examples/own_image.py out/capture "pound the peg" [--server http://127.0.0.1:8000] [--out out/own]
"""

from __future__ import annotations

import argparse
import base64
import io
import json
from pathlib import Path

import numpy as np
from PIL import Image


def mask_png(mask: np.ndarray) -> str:
    """(H, W) bool → base64 PNG (255 = object)."""
    buf = io.BytesIO()
    Image.fromarray(mask.astype(np.uint8) * 255).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


def detector_masks(folder: Path) -> list[dict]:
    """What a lab's detector would give: one named mask per object (here read from the capture's
    instance image and the object names)."""
    instance = np.asarray(Image.open(folder / "instance.png"))
    objects = json.loads((folder / "scene.json").read_text())["objects"]
    out = []
    for o in objects:
        m = instance == o["instance_id"]
        if m.any():
            out.append({"name": o["name"], "mask": mask_png(m)})
    return out


def request(folder: Path, instruction: str) -> dict:
    """The ground request: base64 RGB and 16-bit depth (mm), intrinsics, the camera pose, the objects."""

    def b64(name: str) -> str:
        return base64.b64encode((folder / name).read_bytes()).decode()

    pose = json.loads((folder / "camera_pose.json").read_text())["T_world_camera"]
    return {
        "observation": {
            "rgb": b64("rgb.png"),
            "depth": b64("depth.png"),
            "intrinsics": json.loads((folder / "intrinsics.json").read_text()),
            "T_world_camera": pose,
            "objects": detector_masks(folder),
        },
        "instruction": instruction,
        "options": {"plan": True},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("capture", type=Path, help="folder with rgb.png, depth.png, intrinsics.json, …")
    ap.add_argument("instruction")
    ap.add_argument("--server", help="gateway URL (default: the embedded service in this process)")
    ap.add_argument("--out", type=Path, default=Path("out/own"))
    args = ap.parse_args()
    from services.client import Grow2Client

    if args.server:
        client = Grow2Client(args.server)
    else:
        from fastapi.testclient import TestClient

        from services.common.settings import Settings
        from services.gateway.app import create_app

        client = Grow2Client(http=TestClient(create_app(Settings(broker_url=None))))
    job = client.submit(request(args.capture, args.instruction))
    job = client.wait(job.id, timeout=600)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "result.json").write_text(job.model_dump_json(indent=1) + "\n")
    if job.status != "succeeded":
        raise SystemExit(f"error: the job {job.status}: {job.error}")
    r = job.result
    s = r.selection
    plan = r.plan or {}
    verdict = "ok" if plan.get("success") else f"failed ({plan.get('reason', 'no plan')})"
    print(
        f"tool {s.tool} (grasp {s.grasp_part}, act {s.function_part}), target {s.target} ({s.target_part}); "
        f"regions {sorted(r.regions)}; plan {verdict} -> {args.out / 'result.json'}"
    )


if __name__ == "__main__":
    main()
