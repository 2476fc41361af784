"""The object library: procedural, part-labelled categories with physical hints.

Each category builds a :class:`~services.simulator.shapes.PartMesh` from a seed: sizes and proportions
vary per seed within ranges typical of the real object. Tools lie in their stable pose with their long
axis along x, the grasp end towards −x; containers stand upright. Part names follow the paper's
vocabulary (1–2 concrete words; no body/area/edge/surface words except established names such as
"cooking surface"). Objects that cannot be decomposed (ruler, stick, ball…) have one part named like
the object itself, as the paper's prompt allows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from services.simulator.shapes import (
    Builder,
    PartMesh,
    arc,
    box,
    cylinder,
    ellipsoid,
    extrude,
    revolve,
    torus,
    tube,
)

RGB = tuple[float, float, float]

# Palettes: each part draws its colour from one of these per seed (then jitters it slightly).
WOOD: tuple[RGB, ...] = ((0.62, 0.45, 0.28), (0.72, 0.55, 0.36), (0.52, 0.36, 0.22))
METAL: tuple[RGB, ...] = ((0.70, 0.72, 0.75), (0.60, 0.62, 0.66), (0.78, 0.79, 0.80))
DARK: tuple[RGB, ...] = ((0.14, 0.14, 0.16), (0.22, 0.20, 0.20), (0.10, 0.12, 0.18))
PLASTIC: tuple[RGB, ...] = ((0.80, 0.18, 0.16), (0.16, 0.40, 0.78), (0.18, 0.62, 0.30), (0.95, 0.70, 0.12))
CERAMIC: tuple[RGB, ...] = ((0.93, 0.92, 0.88), (0.55, 0.70, 0.85), (0.85, 0.55, 0.45), (0.60, 0.80, 0.62))
CARDBOARD: tuple[RGB, ...] = ((0.70, 0.55, 0.38), (0.76, 0.62, 0.44))
PAPER: tuple[RGB, ...] = ((0.96, 0.95, 0.92), (0.92, 0.90, 0.84))
GLASS: tuple[RGB, ...] = ((0.62, 0.80, 0.72), (0.55, 0.68, 0.82), (0.45, 0.30, 0.18))
BRISTLE: tuple[RGB, ...] = ((0.90, 0.80, 0.50), (0.25, 0.22, 0.20), (0.85, 0.30, 0.25))
CREAM: tuple[RGB, ...] = ((0.98, 0.93, 0.85), (0.97, 0.78, 0.82), (0.55, 0.32, 0.20))
SPONGE_CAKE: tuple[RGB, ...] = ((0.93, 0.80, 0.52), (0.45, 0.28, 0.16))
CRUST: tuple[RGB, ...] = ((0.72, 0.47, 0.22), (0.62, 0.38, 0.18))
DOUGH: tuple[RGB, ...] = ((0.95, 0.90, 0.76), (0.92, 0.86, 0.70))
BRIGHT: tuple[RGB, ...] = ((0.90, 0.20, 0.20), (0.20, 0.50, 0.90), (0.95, 0.80, 0.10), (0.30, 0.75, 0.35))
BRICK_RED: tuple[RGB, ...] = ((0.66, 0.27, 0.20), (0.58, 0.24, 0.18))
SPONGE_Y: tuple[RGB, ...] = ((0.96, 0.85, 0.30), (0.55, 0.80, 0.40))


@dataclass(frozen=True)
class PartSpec:
    """A named part with its colour palette and the physical hints reasoning and simulation use."""

    name: str
    palette: tuple[RGB, ...]
    sharp: bool = False
    flat: bool = False
    thin: bool = False
    hollow: bool = False
    graspable: bool = False

    def hints(self) -> dict[str, bool]:
        return {k: getattr(self, k) for k in ("sharp", "flat", "thin", "hollow", "graspable")}


@dataclass(frozen=True)
class Category:
    """An object category: parts, material (``hard``/``soft``), density (kg/m³) and its mesh builder."""

    name: str
    parts: tuple[PartSpec, ...]
    material: Literal["hard", "soft"]
    density: float
    builder: Callable[[Builder, np.random.Generator], None] = field(repr=False)
    synonyms: tuple[str, ...] = ()
    symmetry: str | None = None  # proper rotational symmetry in the object frame, see SYMMETRIES

    @property
    def part_names(self) -> list[str]:
        return [p.name for p in self.parts]

    def part(self, name: str) -> PartSpec:
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(f"{self.name} has no part {name!r}; parts are {self.part_names}")

    def build(self, seed: int) -> PartMesh:
        """The category's mesh for ``seed`` (same seed → identical mesh)."""
        rng = np.random.default_rng([int(seed), _stable_hash(self.name)])
        colors = {}
        for p in self.parts:
            base = np.asarray(p.palette[int(rng.integers(len(p.palette)))])
            colors[p.name] = tuple(np.clip(base + rng.normal(0.0, 0.025, 3), 0.0, 1.0))
        b = Builder(self.name, self.part_names, colors)
        self.builder(b, rng)
        return b.build()


def _stable_hash(text: str) -> int:
    """A process-independent 32-bit hash (Python's ``hash`` is salted per process)."""
    h = 2166136261
    for ch in text.encode():
        h = ((h ^ ch) * 16777619) & 0xFFFFFFFF
    return h


CATEGORIES: dict[str, Category] = {}

# Proper rotational symmetries (object frame) that make a pose ambiguous, for pose-error metrics:
# "z"/"x": continuous about that axis; "z2": 180° about z; "d2": 180° about x, y and z; "full": any.
SYMMETRIES = {
    "plate": "z",
    "bowl": "z",
    "cup": "z",
    "bottle": "z",
    "jar": "z",
    "can": "z",
    "cake": "z",
    "ring": "z",
    "funnel": "z",
    "peg": "z",
    "ball": "full",
    "sponge": "d2",
    "block": "d2",
    "brick": "d2",
    "ruler": "d2",
    "box": "z2",
    "dough": "z2",
    "bread": "z2",
    "stick": "x",
    "chopstick": "x",
    "rolling pin": "x",
}


def category(
    name: str,
    parts: Sequence[PartSpec],
    material: Literal["hard", "soft"],
    density: float,
    synonyms: Sequence[str] = (),
) -> Callable[[Callable[[Builder, np.random.Generator], None]], Callable]:
    """Register a builder ``f(builder, rng)`` as the category ``name``."""

    def deco(fn: Callable[[Builder, np.random.Generator], None]) -> Callable:
        if name in CATEGORIES:
            raise ValueError(f"duplicate category {name}")
        CATEGORIES[name] = Category(
            name, tuple(parts), material, density, fn, tuple(synonyms), SYMMETRIES.get(name)
        )
        return fn

    return deco


def get_category(name: str) -> Category:
    """The category called ``name`` or a KeyError listing the known ones."""
    try:
        return CATEGORIES[name]
    except KeyError:
        raise KeyError(f"unknown object category {name!r}; known: {', '.join(sorted(CATEGORIES))}") from None


def build_object(name: str, seed: int) -> PartMesh:
    """Build category ``name`` for ``seed``."""
    return get_category(name).build(seed)


def lathe(
    b: Builder,
    profile: Sequence[Sequence[float]],
    labels: Sequence[str],
    sections: int = 40,
    scale_xy: Sequence[float] = (1.0, 1.0),
    at: Sequence[float] = (0, 0, 0),
    axis: str = "z",
) -> None:
    """Revolve a (radius, z) polyline about z, labelling segment i (profile[i]→profile[i+1]) labels[i]."""
    if len(labels) != len(profile) - 1:
        raise ValueError("one label per profile segment")
    start = 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            b.add(
                labels[start], revolve(profile[start : i + 1], sections, at=at, axis=axis, scale_xy=scale_xy)
            )
            start = i


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _cone(r0: float, r1: float, length: float, x0: float = 0.0, z: float = 0.0, sections: int = 20):
    """Closed truncated cone along +x from x0 (radius r0) to x0+length (radius r1) at height z."""
    prof = [(0.0, 0.0), (r0, 0.0), (r1, length), (0.0, length)]
    m = revolve(prof, sections, axis="x")
    m.apply_translation([x0, 0.0, z])
    return m


def _vessel(
    R: float,
    H: float,
    t: float,
    top: float = 1.0,
    rim_band: float = 0.12,
    bottom_r: float = 1.0,
    sections: int = 40,
) -> tuple[list[tuple[float, float]], list[str]]:
    """Profile of an open, walled vessel (outer wall up, lip, inner wall down) with rim/belly labels."""
    rb, rt = R * bottom_r, R * top
    zb = H * (1 - rim_band)
    rz = rb + (rt - rb) * (1 - rim_band)
    prof = [(0.0, 0.0), (rb, 0.0), (rz, zb), (rt, H), (rt - t, H), (rz - t, zb), (rb - t, t), (0.0, t)]
    return prof, ["belly", "belly", "rim", "rim", "rim", "belly", "belly"]


# ----------------------------------------------------------------------------------------------------------
# Striking, cutting and scraping tools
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


# ----------------------------------------------------------------------------------------------------------
# Utensils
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


# ----------------------------------------------------------------------------------------------------------
# Tableware and containers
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
        PartSpec("cap", PLASTIC),
        PartSpec("neck", GLASS + PLASTIC, hollow=True, graspable=True),
        PartSpec("label", PAPER + BRIGHT, graspable=True),
    ],
    "hard",
    1000,
)
def _bottle(b: Builder, rng: np.random.Generator) -> None:
    R, H = _u(rng, 0.028, 0.038), _u(rng, 0.19, 0.26)
    lathe(b, [(0.0, 0.0), (R, 0.0), (R, 0.6 * H)], ["label"] * 2, 32)
    lathe(
        b,
        [(R, 0.6 * H), (0.8 * R, 0.72 * H), (0.4 * R, 0.82 * H), (0.4 * R, 0.93 * H), (0.0, 0.93 * H)],
        ["neck"] * 4,
        32,
    )
    b.add("cap", cylinder(0.44 * R, 0.07 * H, "z", (0, 0, 0.93 * H + 0.035 * H - 0.001), sections=20))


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


# ----------------------------------------------------------------------------------------------------------
# Food, toys and blocks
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
