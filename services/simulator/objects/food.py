"""The object library: food, toys and blocks (each registered with ``@category``)."""

from __future__ import annotations

import numpy as np

from services.simulator.objects.library import (
    BRICK_RED,
    BRIGHT,
    CREAM,
    CRUST,
    DOUGH,
    METAL,
    SPONGE_CAKE,
    SPONGE_Y,
    WOOD,
    PartSpec,
    _u,
    category,
    lathe,
)
from services.simulator.shapes import (
    Builder,
    box,
    cylinder,
    ellipsoid,
    torus,
)


@category("cake", [PartSpec("frosting", CREAM, flat=True), PartSpec("sponge", SPONGE_CAKE)], "soft", 500)
def _cake(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.07, 0.10), _u(rng, 0.06, 0.09)
    lathe(b, [(0.0, 0.0), (R, 0.0), (R, 0.8 * H)], ["sponge"] * 2, 48)
    lathe(b, [(R, 0.8 * H), (R, H), (0.0, H)], ["frosting"] * 2, 48)
    b.add("frosting", torus(0.8 * R, 0.008, (0, 0, H), "z", 32))


@category("bread", [PartSpec("crust", CRUST)], "soft", 250, ("loaf", "loaf of bread"))
def _bread(b: Builder, rng: np.random.Generator) -> None:
    m = ellipsoid((_u(rng, 0.10, 0.14), _u(rng, 0.05, 0.065), _u(rng, 0.05, 0.07)), (0, 0, 0.015), 3)
    m.vertices[:, 2] = np.maximum(m.vertices[:, 2], 0.0)
    b.add("crust", m)


@category("dough", [PartSpec("dough", DOUGH, flat=True)], "soft", 1100, ("dough ball",))
def _dough(b: Builder, rng: np.random.Generator) -> None:
    m = ellipsoid((_u(rng, 0.05, 0.07), _u(rng, 0.045, 0.06), _u(rng, 0.025, 0.035)), (0, 0, 0.006), 3)
    m.vertices[:, 2] = np.maximum(m.vertices[:, 2], 0.0)
    b.add("dough", m)


@category("sponge", [PartSpec("sponge", SPONGE_Y, flat=True, graspable=True)], "soft", 60)
def _sponge(b: Builder, rng: np.random.Generator) -> None:
    b.add("sponge", box((_u(rng, 0.09, 0.12), _u(rng, 0.06, 0.075), _u(rng, 0.025, 0.04)), (0, 0, 0.02)))


@category("ball", [PartSpec("ball", BRIGHT, graspable=True)], "hard", 400)
def _ball(b: Builder, rng: np.random.Generator) -> None:
    r = _u(rng, 0.025, 0.04)
    b.add("ball", ellipsoid((r, r, r), (0, 0, r), 3))


@category("block", [PartSpec("block", BRIGHT + WOOD, flat=True, graspable=True)], "hard", 700, ("cube",))
def _block(b: Builder, rng: np.random.Generator) -> None:
    s = _u(rng, 0.035, 0.055)
    b.add("block", box((s * _u(rng, 0.9, 1.3), s, s), (0, 0, s / 2)))


@category("brick", [PartSpec("brick", BRICK_RED, flat=True, graspable=True)], "hard", 1900)
def _brick(b: Builder, rng: np.random.Generator) -> None:
    b.add("brick", box((_u(rng, 0.13, 0.17), _u(rng, 0.06, 0.075), _u(rng, 0.04, 0.055)), (0, 0, 0.025)))


@category(
    "ring", [PartSpec("ring", BRIGHT + METAL, thin=True, hollow=True, graspable=True)], "hard", 900, ("hoop",)
)
def _ring(b: Builder, rng: np.random.Generator) -> None:
    r = _u(rng, 0.006, 0.009)
    b.add("ring", torus(_u(rng, 0.035, 0.05), r, (0, 0, r), "z", 40))


@category(
    "peg",
    [PartSpec("head", WOOD + BRIGHT, flat=True), PartSpec("shaft", WOOD + BRIGHT, thin=True)],
    "hard",
    700,
)
def _peg(b: Builder, rng: np.random.Generator) -> None:
    r, h = _u(rng, 0.010, 0.014), _u(rng, 0.06, 0.09)
    b.add("shaft", cylinder(r, h, "z", (0, 0, h / 2), sections=20))
    b.add("head", cylinder(1.7 * r, 0.012, "z", (0, 0, h + 0.006), sections=24))


@category(
    "nail",
    [
        PartSpec("head", METAL, flat=True),
        PartSpec("shank", METAL, thin=True, sharp=True),
        PartSpec("plank", WOOD, flat=True),
    ],
    "hard",
    1500,
)
def _nail(b: Builder, rng: np.random.Generator) -> None:
    px, py, pz, h = _u(rng, 0.10, 0.14), _u(rng, 0.06, 0.09), _u(rng, 0.02, 0.03), _u(rng, 0.035, 0.05)
    b.add("plank", box((px, py, pz), (0, 0, pz / 2)))
    b.add("shank", cylinder(0.003, h, "z", (0, 0, pz + h / 2 - 0.002), sections=12))
    b.add("head", cylinder(0.009, 0.003, "z", (0, 0, pz + h - 0.0005), sections=20))
