"""The object library: striking, cutting and scraping tools (each registered with ``@category``)."""

from __future__ import annotations

import numpy as np

from services.simulator.objects.library import (
    DARK,
    METAL,
    PLASTIC,
    WOOD,
    PartSpec,
    _u,
    category,
)
from services.simulator.shapes import (
    Builder,
    box,
    cylinder,
    extrude,
    tube,
)


@category(
    "hammer",
    [PartSpec("handle", WOOD, thin=True, graspable=True), PartSpec("head", METAL, flat=True)],
    "hard",
    2500,
)
def _hammer(b: Builder, rng: np.random.Generator) -> None:
    L, r = _u(rng, 0.24, 0.32), _u(rng, 0.011, 0.015)
    hx, hy, hz = _u(rng, 0.025, 0.035), _u(rng, 0.09, 0.12), _u(rng, 0.024, 0.032)
    b.add("handle", cylinder(r, L, "x", (L / 2, 0, hz / 2)))
    b.add("head", box((hx, hy, hz), (L + hx / 2 - 0.004, 0, hz / 2)))


@category(
    "mallet",
    [PartSpec("handle", WOOD, thin=True, graspable=True), PartSpec("head", WOOD + DARK, flat=True)],
    "hard",
    900,
)
def _mallet(b: Builder, rng: np.random.Generator) -> None:
    L, R, W = _u(rng, 0.22, 0.30), _u(rng, 0.032, 0.045), _u(rng, 0.09, 0.13)
    b.add("handle", cylinder(0.012, L, "x", (L / 2, 0, R)))
    b.add("head", cylinder(R, W, "y", (L + R - 0.005, 0, R), sections=32))


def _blade_tool(
    b: Builder,
    rng: np.random.Generator,
    outline: np.ndarray,
    thick: float,
    handle_len: float,
    handle_h: float,
) -> None:
    b.add("handle", box((handle_len, 0.022, handle_h), (-handle_len / 2 + 0.005, 0, handle_h / 2)))
    b.add("blade", extrude(outline, thick, z0=handle_h / 2 - thick / 2))


@category(
    "knife",
    [
        PartSpec("handle", DARK + WOOD, graspable=True),
        PartSpec("blade", METAL, sharp=True, flat=True, thin=True),
    ],
    "hard",
    7800,
)
def _knife(b: Builder, rng: np.random.Generator) -> None:
    bl, w = _u(rng, 0.12, 0.20), _u(rng, 0.022, 0.035)
    outline = np.array([(0, -w / 2), (0.75 * bl, -w / 2), (bl, 0.25 * w), (0.85 * bl, w / 2), (0, w / 2)])
    _blade_tool(b, rng, outline, 0.002, _u(rng, 0.09, 0.12), 0.018)


@category(
    "cleaver",
    [
        PartSpec("handle", WOOD + DARK, graspable=True),
        PartSpec("blade", METAL, sharp=True, flat=True, thin=True),
    ],
    "hard",
    7800,
)
def _cleaver(b: Builder, rng: np.random.Generator) -> None:
    bl, w = _u(rng, 0.15, 0.20), _u(rng, 0.075, 0.10)
    outline = np.array([(0, -0.3 * w), (bl, -0.3 * w), (bl, 0.7 * w), (0.05, 0.7 * w), (0, 0.4 * w)])
    _blade_tool(b, rng, outline, 0.003, _u(rng, 0.10, 0.13), 0.02)


@category(
    "spatula",
    [
        PartSpec("handle", DARK + PLASTIC + WOOD, thin=True, graspable=True),
        PartSpec("blade", METAL + DARK, flat=True, thin=True),
    ],
    "hard",
    1500,
    ("turner",),
)
def _spatula(b: Builder, rng: np.random.Generator) -> None:
    L, bl, w = _u(rng, 0.15, 0.20), _u(rng, 0.08, 0.11), _u(rng, 0.06, 0.08)
    b.add("handle", cylinder(0.009, L, "x", (-L / 2 + 0.01, 0, 0.009)))
    t = np.linspace(-np.pi / 2, np.pi / 2, 9)
    outline = np.concatenate(
        [[(0, -0.25 * w)], np.stack([bl - w / 2 + w / 2 * np.cos(t), w / 2 * np.sin(t)], 1), [(0, 0.25 * w)]]
    )
    b.add("blade", extrude(outline, 0.002, z0=0.0))


@category(
    "trowel",
    [
        PartSpec("handle", WOOD + PLASTIC, graspable=True),
        PartSpec("blade", METAL, flat=True, thin=True, sharp=True),
    ],
    "hard",
    3000,
)
def _trowel(b: Builder, rng: np.random.Generator) -> None:
    L, bl, w = _u(rng, 0.10, 0.13), _u(rng, 0.12, 0.16), _u(rng, 0.07, 0.09)
    b.add("handle", cylinder(0.014, L, "x", (-L / 2, 0, 0.014)))
    b.add("handle", tube([(0, 0, 0.014), (0.03, 0, 0.004)], 0.004))
    outline = np.array(
        [
            (0.025, -w / 2),
            (0.025 + 0.55 * bl, -0.42 * w),
            (0.025 + bl, 0.0),
            (0.025 + 0.55 * bl, 0.42 * w),
            (0.025, w / 2),
        ]
    )
    b.add("blade", extrude(outline, 0.002, z0=0.0))


@category(
    "wrench",
    [PartSpec("handle", METAL, flat=True, graspable=True), PartSpec("jaw", METAL, flat=True)],
    "hard",
    7800,
    ("spanner",),
)
def _wrench(b: Builder, rng: np.random.Generator) -> None:
    L, t, s = _u(rng, 0.14, 0.20), 0.008, _u(rng, 0.016, 0.022)
    b.add("handle", box((L, 0.02, t), (L / 2, 0, t / 2)))
    w = s + 0.024
    b.add("jaw", box((0.014, w, t), (L + 0.005, 0, t / 2)))
    for sgn in (-1, 1):
        b.add("jaw", box((0.026, 0.012, t), (L + 0.025, sgn * (s / 2 + 0.006), t / 2)))


@category(
    "screwdriver",
    [
        PartSpec("handle", PLASTIC + DARK, graspable=True),
        PartSpec("shaft", METAL, thin=True, graspable=True),
        PartSpec("tip", METAL, sharp=True, thin=True),
    ],
    "hard",
    3000,
)
def _screwdriver(b: Builder, rng: np.random.Generator) -> None:
    hl, sl, r = _u(rng, 0.09, 0.12), _u(rng, 0.09, 0.15), _u(rng, 0.012, 0.016)
    b.add("handle", cylinder(r, hl, "x", (-hl / 2, 0, r), sections=12))
    b.add("shaft", cylinder(0.003, sl, "x", (sl / 2, 0, r), sections=12))
    b.add("tip", box((0.012, 0.0065, 0.0016), (sl + 0.006, 0, r)))
