"""The object library: tableware and containers (each registered with ``@category``)."""

from __future__ import annotations

import numpy as np

from services.simulator.objects.library import (
    BRIGHT,
    CARDBOARD,
    CERAMIC,
    DARK,
    GLASS,
    METAL,
    PAPER,
    PLASTIC,
    WOOD,
    PartSpec,
    _u,
    _vessel,
    category,
    hollow_profile,
    lathe,
)
from services.simulator.shapes import (
    Builder,
    arc,
    box,
    cylinder,
    ellipsoid,
    tube,
)


@category(
    "plate",
    [PartSpec("rim", CERAMIC, thin=True, graspable=True, sharp=True), PartSpec("well", CERAMIC, flat=True)],
    "hard",
    2400,
)
def _plate(b: Builder, rng: np.random.Generator) -> None:
    R, h = _u(rng, 0.09, 0.13), _u(rng, 0.015, 0.022)
    prof = [
        (0.0, 0.0),
        (0.55 * R, 0.0),
        (R, h),
        (R, h + 0.003),
        (0.97 * R, h + 0.003),
        (0.6 * R, 0.006),
        (0.0, 0.006),
    ]
    lathe(b, prof, ["well", "rim", "rim", "rim", "rim", "well"], 48)


@category(
    "bowl",
    [
        PartSpec("rim", CERAMIC, graspable=True),
        PartSpec("belly", CERAMIC, hollow=True),
        PartSpec("foot", CERAMIC),
    ],
    "hard",
    2400,
)
def _bowl(b: Builder, rng: np.random.Generator) -> None:
    R, H, t = _u(rng, 0.06, 0.09), _u(rng, 0.05, 0.075), 0.004
    prof = [
        (0.0, 0.0),
        (0.45 * R, 0.0),
        (0.45 * R, 0.008),
        (0.55 * R, 0.011),
        (0.95 * R, 0.85 * H),
        (R, H),
        (R - t, H),
        (0.95 * R - t, 0.85 * H),
        (0.55 * R - t, 0.011 + t),
        (0.0, 0.011 + t),
    ]
    lathe(b, prof, ["foot", "foot", "belly", "belly", "rim", "rim", "rim", "belly", "belly"], 48)


@category(
    "mug",
    [
        PartSpec("handle", CERAMIC, graspable=True),
        PartSpec("rim", CERAMIC),
        PartSpec("belly", CERAMIC, hollow=True, graspable=True),
    ],
    "hard",
    2400,
    ("coffee mug",),
)
def _mug(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.034, 0.045), _u(rng, 0.08, 0.11)
    prof, labels = _vessel(R, H, 0.004, rim_band=0.1)
    lathe(b, prof, labels, 40)
    rh = _u(rng, 0.026, 0.034)
    b.add("handle", tube(arc((R - 0.012, 0, H / 2), rh, -1.15, 1.15, "xz", 14), 0.006, 10))


@category(
    "cup",
    [
        PartSpec("rim", PAPER + PLASTIC),
        PartSpec("sleeve", CARDBOARD, graspable=True),
        PartSpec("belly", PAPER + PLASTIC, hollow=True),
    ],
    "hard",
    600,
    ("paper cup",),
)
def _cup(b: Builder, rng: np.random.Generator) -> None:
    Rb, H = _u(rng, 0.026, 0.033), _u(rng, 0.09, 0.12)
    Rt, t = Rb * _u(rng, 1.25, 1.4), 0.002

    def r(z: float) -> float:
        return Rb + (Rt - Rb) * z / H

    zs = [0.0, 0.3 * H, 0.7 * H, 0.9 * H, H]
    prof = (
        [(0.0, 0.0)]
        + [(r(z), z) for z in zs]
        + [(Rt - t, H), (r(0.9 * H) - t, 0.9 * H), (Rb - t, t), (0.0, t)]
    )
    lathe(b, prof, ["belly", "belly", "sleeve", "belly", "rim", "rim", "rim", "belly", "belly"], 40)


@category(
    "bucket",
    [
        PartSpec("handle", METAL, thin=True, graspable=True),
        PartSpec("rim", PLASTIC + METAL),
        PartSpec("belly", PLASTIC + METAL, hollow=True),
    ],
    "hard",
    1000,
    ("pail",),
)
def _bucket(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.055, 0.07), _u(rng, 0.08, 0.11)
    prof, labels = _vessel(R, H, 0.003, top=1.0, bottom_r=0.8, rim_band=0.1)
    lathe(b, prof, labels, 40)
    b.add("handle", tube(arc((0, 0, H - 0.01), R + 0.002, 0.05, np.pi - 0.05, "xz", 18), 0.0025, 8))


@category(
    "basket",
    [
        PartSpec("handle", WOOD + CARDBOARD, graspable=True),
        PartSpec("rim", WOOD + CARDBOARD),
        PartSpec("belly", WOOD + CARDBOARD, hollow=True),
    ],
    "hard",
    400,
)
def _basket(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.07, 0.095), _u(rng, 0.06, 0.08)
    prof, labels = _vessel(R, H, 0.005, top=1.0, bottom_r=0.85, rim_band=0.12)
    lathe(b, prof, labels, 36, scale_xy=(1.25, 1.0))
    b.add("handle", tube(arc((0, 0, H - 0.01), 1.2 * R, 0.12, np.pi - 0.12, "xz", 20), 0.006, 8))


@category(
    "pot",
    [
        PartSpec("handle", DARK + METAL, graspable=True),
        PartSpec("rim", METAL),
        PartSpec("belly", METAL + DARK, hollow=True),
    ],
    "hard",
    2700,
    ("saucepan",),
)
def _pot(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.08, 0.10), _u(rng, 0.07, 0.10)
    prof, labels = _vessel(R, H, 0.003, rim_band=0.1)
    lathe(b, prof, labels, 48)
    for sgn in (-1, 1):
        loop = arc((R - 0.004, 0, 0.8 * H), 0.02, -np.pi / 2, np.pi / 2, "xz", 10) * [sgn, 1, 1]
        b.add("handle", tube(loop, 0.005, 8))


@category(
    "pan",
    [
        PartSpec("handle", DARK, thin=True, graspable=True),
        PartSpec("rim", DARK),
        PartSpec("cooking surface", DARK + METAL, flat=True),
    ],
    "hard",
    2700,
    ("frying pan",),
)
def _pan(b: Builder, rng: np.random.Generator) -> None:
    R, D, L, t = _u(rng, 0.09, 0.12), _u(rng, 0.03, 0.045), _u(rng, 0.15, 0.20), 0.004
    prof = [(0.0, 0.0), (R, 0.0), (1.08 * R, D), (1.08 * R - t, D), (R - t, t), (0.0, t)]
    lathe(b, prof, ["cooking surface", "rim", "rim", "rim", "cooking surface"], 48)
    b.add("handle", cylinder(0.011, L, "x", (1.08 * R + L / 2 - 0.01, 0, 0.8 * D), sections=14))


@category(
    "kettle",
    [
        PartSpec("handle", DARK + PLASTIC, graspable=True),
        PartSpec("spout", METAL, hollow=True),
        PartSpec("lid", METAL + DARK),
        PartSpec("belly", METAL + PLASTIC, hollow=True),
    ],
    "hard",
    1500,
)
def _kettle(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.065, 0.085), _u(rng, 0.12, 0.16)
    prof = [
        (0.0, 0.0),
        (0.9 * R, 0.0),
        (R, 0.2 * H),
        (R, 0.65 * H),
        (0.75 * R, 0.93 * H),
        (0.45 * R, H),
        (0.0, H),
    ]
    lathe(b, prof, ["belly"] * 6, 40)
    lathe(b, [(0.0, H), (0.48 * R, H), (0.3 * R, H + 0.012), (0.0, H + 0.016)], ["lid"] * 3, 32)
    b.add("lid", ellipsoid((0.012, 0.012, 0.01), (0, 0, H + 0.018), 1))
    b.add(
        "spout",
        tube([(-0.8 * R, 0, 0.35 * H), (-(R + 0.035), 0, 0.6 * H), (-(R + 0.06), 0, 0.8 * H)], 0.011, 10),
    )
    b.add("handle", tube(arc((0, 0, H + 0.005), 0.75 * R, 0.25, np.pi - 0.25, "xz", 16), 0.011, 10))


@category(
    "teapot",
    [
        PartSpec("handle", CERAMIC, graspable=True),
        PartSpec("spout", CERAMIC, hollow=True),
        PartSpec("lid", CERAMIC),
        PartSpec("belly", CERAMIC, hollow=True),
    ],
    "hard",
    2400,
)
def _teapot(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.06, 0.08), _u(rng, 0.09, 0.12)
    prof = [(0.0, 0.0), (0.7 * R, 0.0), (R, 0.35 * H), (0.9 * R, 0.75 * H), (0.55 * R, H), (0.0, H)]
    lathe(b, prof, ["belly"] * 5, 40)
    lathe(b, [(0.0, H), (0.58 * R, H), (0.35 * R, H + 0.015), (0.0, H + 0.018)], ["lid"] * 3, 32)
    b.add("lid", ellipsoid((0.01, 0.01, 0.01), (0, 0, H + 0.022), 1))
    b.add(
        "spout",
        tube([(-0.85 * R, 0, 0.3 * H), (-(R + 0.03), 0, 0.55 * H), (-(R + 0.05), 0, 0.85 * H)], 0.009, 10),
    )
    b.add("handle", tube(arc((0.9 * R, 0, 0.55 * H), 0.032, -1.4, 1.4, "xz", 14), 0.007, 10))


@category(
    "bottle",
    [
        PartSpec("cap", PLASTIC, hollow=True),
        PartSpec("neck", GLASS + PLASTIC, hollow=True, graspable=True),
        PartSpec("label", PAPER + BRIGHT, graspable=True),
    ],
    "hard",
    1000,
)
def _bottle(b: Builder, rng: np.random.Generator) -> None:
    """An open bottle: 2 mm walls, the neck open at the top; the cap part is its open pour cap (a collar)."""
    R, H, t = _u(rng, 0.028, 0.038), _u(rng, 0.19, 0.26), 0.002
    outer = [
        (0.0, 0.0),
        (R, 0.0),
        (R, 0.6 * H),
        (0.8 * R, 0.72 * H),
        (0.4 * R, 0.82 * H),
        (0.4 * R, 0.93 * H),
    ]
    prof, labels = hollow_profile(outer, ["label"] * 2 + ["neck"] * 3, t)
    lathe(b, prof, labels, 32)
    r0, r1, z = 0.4 * R - t, 0.44 * R, 0.93 * H
    lathe(b, [(r0, z), (r1, z), (r1, z + 0.012), (r0, z + 0.012), (r0, z)], ["cap"] * 4, 20)


@category(
    "jar",
    [PartSpec("lid", METAL + PLASTIC, flat=True), PartSpec("belly", GLASS, hollow=True, graspable=True)],
    "hard",
    2500,
)
def _jar(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.035, 0.05), _u(rng, 0.08, 0.12)
    lathe(b, [(0.0, 0.0), (R, 0.0), (R, 0.85 * H), (0.85 * R, 0.92 * H), (0.0, 0.92 * H)], ["belly"] * 4, 36)
    b.add("lid", cylinder(0.9 * R, 0.08 * H + 0.004, "z", (0, 0, 0.96 * H - 0.002), sections=36))


@category(
    "can",
    [PartSpec("lid", METAL, flat=True), PartSpec("label", BRIGHT + PAPER, graspable=True)],
    "hard",
    1000,
    ("tin can",),
)
def _can(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.03, 0.038), _u(rng, 0.09, 0.12)
    lathe(b, [(0.0, 0.0), (R, 0.0), (R, 0.95 * H)], ["label"] * 2, 36)
    lathe(b, [(R, 0.95 * H), (0.96 * R, H), (0.0, H)], ["lid"] * 2, 36)


@category(
    "funnel",
    [PartSpec("mouth", PLASTIC + METAL, hollow=True), PartSpec("stem", PLASTIC + METAL, thin=True)],
    "hard",
    950,
)
def _funnel(b: Builder, rng: np.random.Generator) -> None:
    R, h, s, r = _u(rng, 0.05, 0.07), _u(rng, 0.06, 0.08), _u(rng, 0.04, 0.06), _u(rng, 0.007, 0.01)
    t = 0.002
    lathe(b, [(r - t, 0.0), (r, 0.0), (r, s)], ["stem"] * 2, 24)
    lathe(b, [(r, s), (R, s + h), (R - t, s + h), (r - t, s + t)], ["mouth"] * 3, 36)
    lathe(b, [(r - t, s + t), (r - t, 0.0)], ["stem"], 24)


@category(
    "book",
    [
        PartSpec("cover", BRIGHT + DARK, flat=True, graspable=True),
        PartSpec("spine", BRIGHT + DARK, flat=True, graspable=True),
        PartSpec("pages", PAPER),
    ],
    "hard",
    700,
)
def _book(b: Builder, rng: np.random.Generator) -> None:
    w, d, th = _u(rng, 0.14, 0.19), _u(rng, 0.20, 0.25), _u(rng, 0.018, 0.035)
    c = 0.003
    b.add("cover", box((w, d, c), (0, 0, c / 2)))
    b.add("cover", box((w, d, c), (0, 0, th - c / 2)))
    b.add("pages", box((w - 0.006, d - 0.006, th - 2 * c), (0.001, 0, th / 2)))
    b.add("spine", box((c, d, th), (-w / 2 - c / 2 + 0.0005, 0, th / 2)))


@category(
    "box",
    [PartSpec("lid", CARDBOARD, flat=True), PartSpec("carton", CARDBOARD, flat=True, graspable=True)],
    "hard",
    300,
    ("cardboard box",),
)
def _box(b: Builder, rng: np.random.Generator) -> None:
    w, d, h = _u(rng, 0.08, 0.14), _u(rng, 0.08, 0.14), _u(rng, 0.06, 0.11)
    b.add("carton", box((w, d, 0.85 * h), (0, 0, 0.425 * h)))
    b.add("lid", box((w + 0.004, d + 0.004, 0.2 * h), (0, 0, 0.9 * h)))
