"""The Python client against a gateway (``--server``), or an in-process embedded one when none is given:
ground a scene-kit capture sent as a camera image with its objects' masks, then read a region's points."""

import argparse
import json

import numpy as np
from PIL import Image

from services.client import Grow2Client
from services.simulator.io import write_scene
from services.simulator.scene import sample_scene

ap = argparse.ArgumentParser()
ap.add_argument("--server", default=None, help="e.g. http://gpu-server:8000 (default: embedded, in-process)")
args = ap.parse_args()
if args.server:
    c = Grow2Client(args.server, api_key=None)
else:
    from fastapi.testclient import TestClient

    from services.common.settings import Settings
    from services.gateway.app import create_app

    c = Grow2Client(http=TestClient(create_app(Settings(broker_url=None))))

folder = write_scene(sample_scene("pound", 2), "out/client-capture", overwrite=True)
rgb = np.asarray(Image.open(folder / "rgb.png"))
depth_mm = np.asarray(Image.open(folder / "depth.png")).astype(np.uint16)  # registered to rgb
intrinsics = json.loads((folder / "intrinsics.json").read_text())
T = np.asarray(json.loads((folder / "camera_pose.json").read_text())["T_world_camera"])
instance = np.asarray(Image.open(folder / "instance.png"))
objects = [
    {"name": o["name"], "mask": instance == o["instance_id"]}  # your detector's names and masks
    for o in json.loads((folder / "scene.json").read_text())["objects"]
]
job = c.ground(
    rgb,
    depth_mm,
    intrinsics,
    "pound the peg",
    T_world_camera=T,
    robot={"joints": [0.0, -0.6, 0.0, -2.3, 0.0, 1.7, 0.785], "table": "estimate"},
    objects=objects,
    wait=600,
)
r = job.result
pts = c.region_points(r.regions["tool_grasp"], frame="world")  # (N, 3) metres, base frame
print(
    r.selection.tool,
    r.selection.grasp_part,
    pts.shape,
    "plan",
    "ok" if r.plan and r.plan["success"] else r.plan,
)
