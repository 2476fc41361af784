"""The overlay PNG: only points the camera sees are drawn, coinciding regions stay distinguishable, and it
has a legend."""

from types import SimpleNamespace

import numpy as np
from PIL import Image

from services.common.camera import Intrinsics
from services.pipeline.report import COLORS, overlay_png, visible

K = Intrinsics(fx=100.0, fy=100.0, cx=32.0, cy=24.0, width=64, height=48)


def test_points_behind_the_observed_surface_are_not_visible():
    depth = np.full((48, 64), 1.0)
    front = np.array([[0.0, 0.0, 0.995], [0.1, 0.05, 1.0]])  # on or just before the surface
    behind = np.array([[0.0, 0.0, 1.2], [0.05, 0.0, 1.5]])  # hidden by it
    outside = np.array([[5.0, 0.0, 1.0]])  # projects off the image
    uv = visible(np.r_[front, behind, outside], depth, K)
    np.testing.assert_array_equal(uv, [[32, 24], [42, 29]])
    depth[24, 32] = 0.0  # no depth there: the point counts as seen
    assert len(visible(behind[:1], depth, K)) == 1


def test_coinciding_regions_are_striped_and_a_legend_is_drawn(tmp_path):
    k = Intrinsics(fx=500.0, fy=500.0, cx=320.0, cy=240.0, width=640, height=480)
    ys, xs = np.mgrid[100:110, 300:320]
    pts = np.c_[(xs.ravel() + 0.5 - 320) / 500, (ys.ravel() + 0.5 - 240) / 500, np.ones(xs.size)]
    same = SimpleNamespace(points=pts)
    result = {
        "instruction": "pound the peg",
        "selection": {
            "tool": "block", "target": "peg", "grasp_part": "block", "function_part": "block",
            "target_part": "head",
        },
        "_arrays": {
            "rgb": np.zeros((480, 640, 3), np.uint8),
            "depth": np.full((480, 640), 1.0),
            "masks": {},
            "tool_id": "block",
            "target_id": "peg",
            "regions": {"tool_grasp": same, "tool_function": same},
            "K": k,
        },
    }  # fmt: skip
    overlay_png(result, tmp_path / "o.png")
    img = np.asarray(Image.open(tmp_path / "o.png"))
    patch = img[100:110, 300:320].reshape(-1, 3)
    green = (patch == COLORS["tool_grasp"]).all(axis=1).sum()
    red = (patch == COLORS["tool_function"]).all(axis=1).sum()
    assert green + red == 200 and min(green, red) >= 80  # both regions show, in stripes
    box = img[414:476, 4:200].reshape(-1, 3)  # the legend: a white box at the bottom left with 4 swatches
    assert (box == 255).all(axis=1).mean() > 0.5
    for col in (COLORS["tool_grasp"], COLORS["tool_function"], (255, 160, 0), (0, 220, 220)):
        assert (box == col).all(axis=1).sum() >= 50, col
