"""The job viewer in a real headless Chromium (Debian's ``chromium``, software WebGL): the page served by
``GET /v1/jobs/{id}/view`` loads with no console errors and no network, the first view lines up with the
camera image (tool and target drawn where their masks are), and the Panda's animation advances."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from services.common.observation import rle_decode
from services.common.settings import Settings
from services.gateway.app import create_app

pytestmark = [pytest.mark.slow, pytest.mark.browser]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


def _chromium(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    if CHROMIUM is None:
        pytest.fail("chromium is not installed: apt-get install chromium (.ci/run does)")
    return subprocess.run([CHROMIUM, *FLAGS, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("viewer")
    client = TestClient(create_app(Settings(broker_url=None, artifacts_dir=tmp / "a")))
    body = {"scene": {"task": "pound", "seed": 2}, "options": {"reconstructor": "oracle", "n_views": 2}}
    r = client.post("/v1/ground?wait=600", json=body)
    assert r.status_code == 200 and r.json()["status"] == "succeeded", r.text
    page = client.get(f"/v1/jobs/{r.json()['id']}/view")
    return client, r.json(), page, tmp


def test_the_page_is_served_self_contained(job):
    client, _, page, _ = job
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page.text)  # nothing from the network
    assert client.get("/v1/jobs/nope/view").status_code == 404


def test_it_loads_without_errors_and_the_animation_advances(job):
    _, _, page, tmp = job
    path = tmp / "view.html"
    path.write_text(page.text)
    out = _chromium("--window-size=800,600", "--virtual-time-budget=8000", "--enable-logging=stderr", "--v=0",
                    "--dump-dom", path.as_uri())  # fmt: skip
    body = re.search(r"<body[^>]*>", out.stdout).group(0)
    attrs = dict(re.findall(r'data-(\w+)="([^"]*)"', body))
    assert attrs["ready"] == "1" and attrs["errors"] == "", (body, out.stderr[-2000:])
    assert "Uncaught" not in out.stderr
    assert int(attrs["advanced"]) >= 3 and int(attrs["frame"]) > 0  # the Panda moved along its trajectory


def test_the_first_view_shows_the_objects_where_the_camera_saw_them(job):
    _, j, page, tmp = job
    res = j["result"]
    W, H = res["observation"]["intrinsics"]["width"], res["observation"]["intrinsics"]["height"]
    path = tmp / "view.html"
    path.write_text(page.text)
    shot = tmp / "shot.png"
    _chromium(f"--window-size={W},{H}", "--hide-scrollbars", "--virtual-time-budget=2000",
              f"--screenshot={shot}", path.as_uri() + "#frame=0&panel=0")  # fmt: skip
    hsv = np.asarray(Image.open(shot).convert("RGB").convert("HSV")).astype(int)[:H, :W]
    hue, sat, val = hsv[..., 0] * 360 // 255, hsv[..., 1], hsv[..., 2]
    coloured = (sat > 90) & (val > 50)
    tool_px = coloured & ((hue < 160) | (hue > 340))  # orange mesh, green grasp, red function points
    target_px = coloured & (hue >= 200) & (hue <= 300)  # purple mesh, blue function points
    sel = res["selection"]
    from scipy.ndimage import binary_dilation

    for name, px in ((sel["tool"], tool_px), (sel["target"], target_px)):
        mask = rle_decode(res["objects"][name]["rle"])
        near = binary_dilation(mask, iterations=4)
        ys, xs = np.nonzero(mask)  # judged within 40 px of the object (the robot's axes are elsewhere)
        window = np.zeros_like(mask)
        window[max(ys.min() - 40, 0) : ys.max() + 40, max(xs.min() - 40, 0) : xs.max() + 40] = True
        px = px & window
        precision = (px & near).sum() / max(px.sum(), 1)
        recall = (px & mask).sum() / mask.sum()
        assert px.sum() > 50 and precision > 0.7 and recall > 0.5, (name, px.sum(), precision, recall)


def test_the_tool_and_its_regions_leave_with_the_hand(job):
    """At the last waypoint (the post-pound pose, at the peg) nothing tool-coloured is left where the block
    lay: its mesh and both its regions moved with the hand."""
    _, j, page, tmp = job
    res = j["result"]
    W, H = res["observation"]["intrinsics"]["width"], res["observation"]["intrinsics"]["height"]
    path = tmp / "view.html"
    path.write_text(page.text)
    counts = []
    for frame in (0, len(res["plan"]["trajectory"]["positions"]) - 1):
        shot = tmp / f"shot{frame}.png"
        _chromium(f"--window-size={W},{H}", "--hide-scrollbars", "--virtual-time-budget=2000",
                  f"--screenshot={shot}", path.as_uri() + f"#frame={frame}&panel=0")  # fmt: skip
        hsv = np.asarray(Image.open(shot).convert("RGB").convert("HSV")).astype(int)[:H, :W]
        hue, sat, val = hsv[..., 0] * 360 // 255, hsv[..., 1], hsv[..., 2]
        tool_px = (sat > 90) & (val > 50) & ((hue < 160) | (hue > 340))
        counts.append(int((tool_px & rle_decode(res["objects"][res["selection"]["tool"]]["rle"])).sum()))
    assert counts[0] > 200 and counts[1] < 0.1 * counts[0], counts


def test_the_job_as_a_rerun_recording(job, tmp_path):
    """``GET /v1/jobs/{id}/rerun``: an .rrd that Rerun's own reader (``rerun rrd print``) lists with the
    camera, images, masks, meshes, regions, poses, and one pose of every Panda link per waypoint."""
    client, j, _, _ = job
    r = client.get(f"/v1/jobs/{j['id']}/rerun")
    assert r.status_code == 200 and r.content[:4] == b"RRF2", r.text[:200]
    path = tmp_path / "job.rrd"
    path.write_bytes(r.content)
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    env = {
        **os.environ,
        "HOME": str(tmp_path),
        "XDG_CONFIG_HOME": str(tmp_path / ".config"),
    }  # a first session
    out = subprocess.run(
        [rerun, "rrd", "print", str(path)], capture_output=True, text=True, env=env, timeout=120
    )
    rows: dict[str, int] = {}
    for m in re.finditer(
        r"^Chunk\(\S+\) with (\d+) rows .*? - (\S+) - data columns: \[(.*)\]$", out.stdout, re.M
    ):
        rows[m.group(2)] = rows.get(m.group(2), 0) + int(m.group(1))
    expected = {
        "/world/camera", "/world/camera/rgb", "/world/camera/depth", "/world/camera/masks", "/world/tool/mesh",
        "/world/target/mesh", "/world/tool/regions/tool_grasp", "/world/tool/regions/tool_function",
        "/world/regions/target_function", "/world/poses/grasp", "/summary", "/plan/joints/panda_joint1",
    }  # fmt: skip
    assert expected <= set(rows), sorted(rows)
    n = len(j["result"]["plan"]["trajectory"]["positions"])
    assert rows["/world/robot/panda_hand"] == n and rows["/plan/joints/panda_joint7"] == n
