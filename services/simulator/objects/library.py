"""The object library's machinery: palettes, part specs, the category registry and shared profile helpers.

The categories themselves live in the family modules of this package (tools, utensils, containers,
food); see the package docstring.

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
    revolve,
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
        # A ball has no facet to rest on: physics rolls it wherever it is put down.
        b = Builder(self.name, self.part_names, colors, rest=self.symmetry != "full")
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


def hollow_profile(
    outer: Sequence[Sequence[float]], labels: Sequence[str], t: float, lip: str | None = None
) -> tuple[list[tuple[float, float]], list[str]]:
    """A walled, open-mouthed vessel from its outer (radius, z) profile, metres.

    ``outer`` runs from the bottom centre (0, z0) out and up to the mouth's edge (r_m, z_m), with r_m > t;
    the wall is ``t`` thick: the inner surface is the outer one moved ``t`` along its inward normals (each
    vertex along the mean of its two segments' normals), run back down to the axis at z0 + t. Segment
    labels mirror the outer ones; the lip (the mouth's top face) is labelled ``lip`` (default: the last
    outer label). Returns the closed profile and its labels, for :func:`lathe`.
    """
    P = np.asarray(outer, dtype=np.float64)
    if len(P) < 3 or P[0, 0] != 0.0 or P[-1, 0] <= t:
        raise ValueError("the outer profile runs from the axis to a mouth wider than the wall")
    d = np.diff(P, axis=0)
    n = np.stack([d[:, 1], -d[:, 0]], axis=1) / np.linalg.norm(d, axis=1, keepdims=True)  # outward
    vn = np.concatenate([n[:1], n[:-1] + n[1:], n[-1:]])
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    # a vertex's offset along the mean normal reaches the wall's thickness on both of its segments
    cos = np.ones(len(P))
    cos[1:-1] = np.maximum(np.einsum("ij,ij->i", vn[1:-1], n[:-1]), 0.3)
    inner = P - vn * (t / cos)[:, None]
    inner[-1] = (P[-1, 0] - t, P[-1, 1])  # the lip is flat: the mouth's inner edge at the mouth's height
    inner[0] = (0.0, P[0, 1] + t)
    prof = [tuple(map(float, q)) for q in P] + [tuple(map(float, q)) for q in inner[::-1]]
    labs = list(labels) + [lip or labels[-1]] + list(labels[::-1])
    return prof, labs
