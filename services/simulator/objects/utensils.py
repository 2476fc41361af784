"""The object library: utensils (each registered with ``@category``)."""

from __future__ import annotations

import numpy as np

from services.simulator.objects.library import (
    BRISTLE,
    DARK,
    METAL,
    PLASTIC,
    WOOD,
    PartSpec,
    _cone,
    _u,
    category,
    lathe,
)
from services.simulator.shapes import (
    Builder,
    arc,
    box,
    cylinder,
    extrude,
    tube,
)


def _dish(rb: float, d: float, t: float) -> tuple[list[tuple[float, float]], list[str]]:
    prof = [(0.0, 0.0), (0.6 * rb, 0.2 * d), (rb, d), (rb - t, d), (0.6 * rb - t, 0.2 * d + t), (0.0, t)]
    return prof, ["bowl"] * 5


@category(
    "spoon",
    [
        PartSpec("handle", METAL + WOOD, thin=True, graspable=True),
        PartSpec("bowl", METAL + WOOD, hollow=True),
    ],
    "hard",
    4000,
)
def _spoon(b: Builder, rng: np.random.Generator) -> None:
    rb, L = _u(rng, 0.017, 0.024), _u(rng, 0.10, 0.14)
    prof, labels = _dish(rb, 0.008, 0.0015)
    lathe(b, prof, labels, 24, scale_xy=(1.5, 1.0), at=(1.5 * rb, 0, 0))
    b.add("handle", box((L, 0.012, 0.004), (-L / 2 + 0.004, 0, 0.006)))


@category(
    "ladle",
    [
        PartSpec("handle", METAL + DARK, thin=True, graspable=True),
        PartSpec("bowl", METAL + DARK, hollow=True),
    ],
    "hard",
    3000,
)
def _ladle(b: Builder, rng: np.random.Generator) -> None:
    rb, d, L = _u(rng, 0.035, 0.05), _u(rng, 0.03, 0.045), _u(rng, 0.20, 0.28)
    prof = [
        (0.0, 0.0),
        (0.8 * rb, 0.15 * d),
        (rb, d),
        (rb - 0.002, d),
        (0.8 * rb - 0.002, 0.15 * d + 0.002),
        (0.0, 0.002),
    ]
    lathe(b, prof, ["bowl"] * 5, 32)
    b.add("handle", tube([(rb - 0.004, 0, d), (rb + 0.04, 0, d + 0.004), (rb + L, 0, d + 0.004)], 0.005, 8))


@category(
    "scoop",
    [PartSpec("handle", PLASTIC + WOOD, graspable=True), PartSpec("bowl", METAL + PLASTIC, hollow=True)],
    "hard",
    2000,
)
def _scoop(b: Builder, rng: np.random.Generator) -> None:
    rb, d, L = _u(rng, 0.03, 0.04), _u(rng, 0.025, 0.035), _u(rng, 0.09, 0.12)
    prof = [(0.0, 0.0), (rb, 0.0), (rb, d), (rb - 0.002, d), (rb - 0.002, 0.002), (0.0, 0.002)]
    lathe(b, prof, ["bowl"] * 5, 32)
    b.add("handle", cylinder(0.011, L, "x", (rb + L / 2 - 0.003, 0, 0.6 * d), sections=12))


@category(
    "fork",
    [
        PartSpec("handle", METAL + DARK, thin=True, graspable=True),
        PartSpec("tines", METAL, sharp=True, thin=True),
    ],
    "hard",
    7800,
)
def _fork(b: Builder, rng: np.random.Generator) -> None:
    L, tl, w = _u(rng, 0.10, 0.13), _u(rng, 0.04, 0.05), _u(rng, 0.020, 0.026)
    b.add("handle", box((L, 0.016, 0.004), (-L / 2, 0, 0.002)))
    b.add("tines", box((0.012, w, 0.003), (0.006, 0, 0.0015)))
    for y in np.linspace(-w / 2 + 0.0015, w / 2 - 0.0015, 4):
        b.add("tines", box((tl, 0.0025, 0.0025), (0.012 + tl / 2, y, 0.00125)))


@category("chopstick", [PartSpec("chopstick", WOOD + DARK, thin=True, graspable=True)], "hard", 700)
def _chopstick(b: Builder, rng: np.random.Generator) -> None:
    b.add("chopstick", _cone(_u(rng, 0.0035, 0.0045), 0.0018, _u(rng, 0.22, 0.26), sections=10))


@category(
    "whisk",
    [PartSpec("handle", METAL + PLASTIC, graspable=True), PartSpec("wires", METAL, thin=True)],
    "hard",
    1500,
)
def _whisk(b: Builder, rng: np.random.Generator) -> None:
    L, lw, lh = _u(rng, 0.10, 0.13), _u(rng, 0.10, 0.13), _u(rng, 0.025, 0.032)
    b.add("handle", cylinder(0.012, L, "x", (-L / 2, 0, lh), sections=14))
    t = np.linspace(0, np.pi, 15)
    for ang in np.linspace(0, np.pi, 4, endpoint=False):
        path = np.stack([lw * np.sin(t), lh * np.cos(t) * np.cos(ang), lh * np.cos(t) * np.sin(ang)], 1)
        b.add("wires", tube(path + [0, 0, lh], 0.0013, 6))


@category(
    "tongs",
    [
        PartSpec("hinge", METAL),
        PartSpec("arm", METAL, thin=True, graspable=True),
        PartSpec("tip", METAL + DARK, flat=True),
    ],
    "hard",
    3000,
)
def _tongs(b: Builder, rng: np.random.Generator) -> None:
    L, spread = _u(rng, 0.20, 0.26), _u(rng, 0.03, 0.05)
    b.add("hinge", cylinder(0.012, 0.008, "z", (0, 0, 0.004), sections=16))
    for sgn in (-1, 1):
        ang = np.arctan2(spread / 2, L)
        b.add(
            "arm",
            box(
                (L, 0.012, 0.003), (L / 2 * np.cos(ang), sgn * L / 2 * np.sin(ang), 0.0015), (0, 0, sgn * ang)
            ),
        )
        b.add("tip", box((0.035, 0.016, 0.004), (L + 0.012, sgn * (spread / 2 + 0.002), 0.002)))


@category(
    "pen",
    [
        PartSpec("cap", PLASTIC + DARK),
        PartSpec("barrel", PLASTIC + DARK + METAL, thin=True, graspable=True),
        PartSpec("tip", METAL, sharp=True),
    ],
    "hard",
    1200,
)
def _pen(b: Builder, rng: np.random.Generator) -> None:
    L, r = _u(rng, 0.11, 0.13), _u(rng, 0.0045, 0.0055)
    b.add("barrel", cylinder(r, L, "x", (L / 2, 0, r), sections=12))
    b.add("tip", _cone(r, 0.0008, 0.018, x0=L, z=r, sections=12))
    b.add("cap", cylinder(r + 0.0007, 0.03, "x", (-0.012, 0, r), sections=12))
    b.add("cap", box((0.025, 0.002, 0.0025), (-0.012, 0, 2 * r + 0.0008)))


@category(
    "hook",
    [PartSpec("shaft", METAL + DARK, thin=True, graspable=True), PartSpec("tip", METAL + DARK, thin=True)],
    "hard",
    7800,
)
def _hook(b: Builder, rng: np.random.Generator) -> None:
    L, rh, r = _u(rng, 0.18, 0.24), _u(rng, 0.02, 0.03), 0.004
    b.add("shaft", tube([(0, 0, r), (L, 0, r)], r, 8))
    b.add("tip", tube(arc((L, rh, r), rh, -np.pi / 2, np.pi * 0.75, "xy", 14), r, 8))


@category("stick", [PartSpec("stick", WOOD, thin=True, graspable=True)], "hard", 700, ("rod", "dowel"))
def _stick(b: Builder, rng: np.random.Generator) -> None:
    r = _u(rng, 0.006, 0.01)
    b.add("stick", _cone(r, r * _u(rng, 0.7, 1.0), _u(rng, 0.25, 0.35), sections=14))


@category(
    "ruler", [PartSpec("ruler", PLASTIC + WOOD + METAL, flat=True, thin=True, graspable=True)], "hard", 1200
)
def _ruler(b: Builder, rng: np.random.Generator) -> None:
    b.add("ruler", box((_u(rng, 0.25, 0.32), _u(rng, 0.03, 0.04), 0.003), (0, 0, 0.0015)))


@category(
    "rolling pin",
    [PartSpec("handle", WOOD + DARK, graspable=True), PartSpec("roller", WOOD, flat=False)],
    "hard",
    700,
)
def _rolling_pin(b: Builder, rng: np.random.Generator) -> None:
    R, L, hl = _u(rng, 0.024, 0.032), _u(rng, 0.20, 0.25), _u(rng, 0.06, 0.08)
    b.add("roller", cylinder(R, L, "x", (0, 0, R), sections=32))
    for sgn in (-1, 1):
        b.add("handle", cylinder(0.012, hl, "x", (sgn * (L / 2 + hl / 2 - 0.003), 0, R), sections=14))


@category(
    "brush",
    [
        PartSpec("handle", WOOD + PLASTIC, thin=True, graspable=True),
        PartSpec("ferrule", METAL),
        PartSpec("bristles", BRISTLE, flat=True),
    ],
    "hard",
    600,
    ("paintbrush",),
)
def _brush(b: Builder, rng: np.random.Generator) -> None:
    L, w = _u(rng, 0.14, 0.18), _u(rng, 0.025, 0.045)
    b.add("handle", cylinder(0.007, L, "x", (-L / 2, 0, 0.008), sections=12))
    b.add("ferrule", box((0.025, w, 0.012), (0.0125, 0, 0.008)))
    b.add("bristles", box((0.04, w - 0.002, 0.009), (0.045, 0, 0.008)))


@category(
    "broom",
    [
        PartSpec("handle", WOOD + PLASTIC, thin=True, graspable=True),
        PartSpec("head", PLASTIC + WOOD),
        PartSpec("bristles", BRISTLE, flat=True),
    ],
    "hard",
    500,
    ("hand broom",),
)
def _broom(b: Builder, rng: np.random.Generator) -> None:
    L, w = _u(rng, 0.18, 0.25), _u(rng, 0.14, 0.20)
    b.add("handle", cylinder(0.011, L, "x", (-L / 2, 0, 0.015), sections=14))
    b.add("head", box((0.04, w, 0.03), (0.02, 0, 0.015)))
    b.add("bristles", box((0.05, w - 0.01, 0.024), (0.065, 0, 0.012)))


@category(
    "dustpan",
    [
        PartSpec("handle", PLASTIC, graspable=True),
        PartSpec("tray", PLASTIC, flat=True, hollow=True),
        PartSpec("lip", PLASTIC + DARK, flat=True, thin=True),
    ],
    "hard",
    950,
)
def _dustpan(b: Builder, rng: np.random.Generator) -> None:
    d, w, h, L = _u(rng, 0.16, 0.20), _u(rng, 0.18, 0.24), _u(rng, 0.04, 0.06), _u(rng, 0.09, 0.12)
    b.add("tray", box((d, w, 0.003), (d / 2, 0, 0.0015)))
    b.add("tray", box((0.003, w, h), (0.0015, 0, h / 2)))
    for sgn in (-1, 1):
        b.add(
            "tray",
            extrude([(0, 0), (d, 0), (0, h)], 0.003, z0=-0.0015, rpy=(np.pi / 2, 0, 0)).apply_translation(
                [0, sgn * (w / 2 - 0.0015), 0]
            ),
        )
    b.add("lip", box((0.025, w, 0.0015), (d + 0.012, 0, 0.00075)))
    b.add("handle", cylinder(0.012, L, "x", (-L / 2, 0, h * 0.6), sections=14))
