"""A CPU part segmenter for reconstructed meshes: split an object's mesh into its named parts by shape.

For servers without SAM3: given a mesh (any frame, metres), the part names the reasoner listed for it and
the up direction (the support plane's normal), every face gets one part name. Pure numpy + scikit-learn.

Method, by layout (read from the mesh's extents in the frame x = horizontal major axis, z = up):

- **elongated** (lying tools: hammer, knife, spoon, broom, pan…): the surface is sampled and cut along x
  into contiguous segments, one per part in the chain, where the cross-section (width and height) changes
  most: the k − 1 cuts minimise the within-segment variance of log width and log height (exhaustive over
  60 bins). The chain's orientation puts slender parts (handle, shaft…) where the cross-section is small
  and tips at the smaller end; a slender part at both ends (a rolling pin's handles) is tried as well.
  Parts of a vessel (rim, cooking surface…) form one segment of the chain, then split as a vessel.
- **upright** (vessels standing on the table: mug, kettle, bottle…): the body is a surface of revolution
  about a vertical axis (fitted as a circle to the lower third); what sticks out of its radius profile, or
  above its top, is split into components (DBSCAN): the one leaning outwards as it rises is the spout,
  one on the axis above the top is the lid, the rest handles. The body is cut into vertical bands: rim at
  the top, foot at the bottom, a sleeve around the middle, and a chain (label → neck → cap) where the
  radius profile changes.
- **flat** (plates, books, trays): a round flat object splits radially where its height profile steps
  (well inside, rim outside); a box-like one by face orientation (covers on top and bottom, the spine on
  one long side, pages on the others).

Names outside these rules fall back to the chain. ``"whole"`` (every face one part) only for one part.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

SLENDER = {"handle", "shaft", "barrel", "stick", "stem", "arm", "shank", "chopstick", "grip", "spine_rod"}
TIPS = {"tip", "point", "tines", "nib"}
VESSEL = {"rim", "belly", "cooking surface", "well", "foot", "sleeve", "label", "neck", "cap", "lid", "mouth"}
APPENDAGES = {"handle", "spout", "lid"}
VERTICAL_RANK = {"foot": 0, "stem": 0, "label": 1, "belly": 1, "neck": 2, "cap": 3, "lid": 3, "mouth": 3}
BOX_FACES = {"cover", "spine", "pages"}
FLAT = {"blade", "lip", "tray", "jaw", "bristles", "cover", "tines"}


@dataclass
class PartSegmentation:
    """Per-face part index into ``parts`` (F,) int, the layout it was read as and what was decided."""

    labels: np.ndarray
    parts: list[str]
    layout: str
    notes: list[str]

    def face_mask(self, part: str) -> np.ndarray:
        """(F,) bool faces of ``part`` (all faces when the part is not in the list: a one-part object)."""
        if part not in self.parts:
            return np.ones(len(self.labels), bool)
        return self.labels == self.parts.index(part)


def _frame(points: np.ndarray, weights: np.ndarray, up: np.ndarray | None) -> np.ndarray:
    """(3, 3) rows x, y, z: z = up (or the least-spread axis), x the major horizontal axis."""
    c = np.average(points, axis=0, weights=weights)
    d = points - c
    cov = (d * weights[:, None]).T @ d / weights.sum()
    _, vec = np.linalg.eigh(cov)
    if up is None or not np.isfinite(up).all() or np.linalg.norm(up) < 1e-9:
        z = vec[:, 0]
    else:
        z = np.asarray(up, float) / np.linalg.norm(up)
    p = np.eye(3) - np.outer(z, z)
    cov_h = p @ cov @ p
    _, vh = np.linalg.eigh(cov_h)
    x = vh[:, 2]
    y = np.cross(z, x)
    return np.stack([x, y, z])


def _sample(v: np.ndarray, f: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-uniform surface points (n, 3) and their face ids (n,)."""
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    p = area / area.sum() if area.sum() > 0 else np.full(len(f), 1 / len(f))
    fid = rng.choice(len(f), size=n, p=p)
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    t = tri[fid]
    return t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0]), fid


def _extent(x: np.ndarray) -> float:
    return float(np.percentile(x, 98) - np.percentile(x, 2)) if len(x) else 0.0


# ------------------------------------------------------------------------------------------ 1-D cuts
def _profile(t: np.ndarray, feats: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bin points by ``t`` in [0, 1): per bin the count (B,), feature means (B, D) and bin edges (B + 1,)."""
    edges = np.linspace(0, 1, bins + 1)
    idx = np.clip((t * bins).astype(int), 0, bins - 1)
    count = np.bincount(idx, minlength=bins).astype(float)
    sums = np.stack([np.bincount(idx, feats[:, d], minlength=bins) for d in range(feats.shape[1])], 1)
    means = np.where(count[:, None] > 0, sums / np.maximum(count, 1)[:, None], np.nan)
    # empty bins borrow their neighbour's values (they carry no weight)
    for d in range(means.shape[1]):
        col = means[:, d]
        ok = np.isfinite(col)
        if ok.any():
            means[:, d] = np.interp(np.arange(bins), np.flatnonzero(ok), col[ok])
    return count, means, edges


def _best_cuts(count: np.ndarray, means: np.ndarray, k: int, min_bins: int = 2) -> tuple[list[int], float]:
    """Cut B bins into ``k`` contiguous segments minimising the count-weighted within-segment variance of
    the bin features; returns the k − 1 cut bin indices and the cost."""
    b = len(count)
    if k <= 1:
        return [], _segment_cost(count, means, 0, b)
    best, best_cost = None, np.inf
    for cuts in itertools.combinations(range(min_bins, b - min_bins + 1), k - 1):
        if any(c2 - c1 < min_bins for c1, c2 in itertools.pairwise(cuts)):
            continue
        bounds = (0, *cuts, b)
        cost = sum(_segment_cost(count, means, s, e) for s, e in itertools.pairwise(bounds))
        if cost < best_cost:
            best, best_cost = list(cuts), cost
    return (best or []), float(best_cost)


def _segment_cost(count: np.ndarray, means: np.ndarray, s: int, e: int) -> float:
    w = count[s:e]
    if w.sum() == 0:
        return 0.0
    m = means[s:e]
    mu = np.average(m, axis=0, weights=w)
    return float((w[:, None] * (m - mu) ** 2).sum())


# ------------------------------------------------------------------------------------------ layouts
def _chain(
    t: np.ndarray, width: np.ndarray, height: np.ndarray, names: list[str], notes: list[str]
) -> np.ndarray:
    """Points at normalised position ``t`` along the axis → index into ``names`` (the chain, in order)."""
    bins = 60 if len(names) <= 3 else 40
    # cross-section per bin: width and height extents of the points in it (log, so steps are relative)
    idx = np.clip((t * bins).astype(int), 0, bins - 1)
    w_ext = np.zeros(bins)
    h_ext = np.zeros(bins)
    for i in range(bins):
        sel = idx == i
        if sel.sum() >= 3:
            w_ext[i] = np.ptp(width[sel])
            h_ext[i] = np.ptp(height[sel])
    ok = w_ext > 0
    if not ok.any():
        return np.zeros(len(t), int)
    for arr in (w_ext, h_ext):
        arr[~ok] = np.interp(np.flatnonzero(~ok), np.flatnonzero(ok), arr[ok])
    feats = np.log(np.stack([w_ext, h_ext], 1) + 1e-3)
    count = np.bincount(idx, minlength=bins).astype(float)
    count = np.where(count > 0, 1.0, 0.0)  # every length of the object counts alike, not its area
    area = np.exp(feats).prod(axis=1)

    thin = np.abs(feats[:, 0] - feats[:, 1])  # |log(width / height)|: 0 round or square, large flat

    def score(order: list[str], cuts: list[int]) -> float:
        """Lower is better: slender parts small and round, flat parts thin, bulky parts large, tips small."""
        bounds = (0, *cuts, bins)
        sizes = np.array([np.log(np.median(area[a:b]) + 1e-9) for a, b in itertools.pairwise(bounds)])
        flat = np.array([np.median(thin[a:b]) for a, b in itertools.pairwise(bounds)])
        ds, dt = sizes - sizes.mean(), flat - flat.mean()
        s = 0.0
        for i, name in enumerate(order):
            if name in SLENDER:
                s += ds[i] + dt[i]
            elif name in TIPS:
                s += ds[i]
            elif name in FLAT:
                s -= dt[i]
            elif name not in VESSEL:
                s -= ds[i]
        return s

    k = len(names)
    cuts, cost = _best_cuts(count, feats, k)
    options = [(list(names), cuts, cost), (list(reversed(names)), cuts, cost)]
    if k == 2 and (names[0] in SLENDER) != (names[1] in SLENDER):  # slender at both ends (rolling pin)
        slim = names[0] if names[0] in SLENDER else names[1]
        bulk = names[1] if slim == names[0] else names[0]
        cuts3, cost3 = _best_cuts(count, feats, 3, min_bins=3)
        if cost3 < 0.4 * cost and len(cuts3) == 2:
            options.append(([slim, bulk, slim], cuts3, cost3))
    order, cuts, _ = min(options, key=lambda o: score(o[0], o[1]) + (0 if len(o[0]) == k else -1.0))
    notes.append("chain " + " → ".join(order))
    seg = np.searchsorted(np.asarray(cuts), idx, side="right")
    return np.array([names.index(order[s]) for s in range(len(order))])[seg]


def _vessel(p: np.ndarray, names: list[str], notes: list[str], rng: np.random.Generator) -> np.ndarray:
    """Points (N, 3) in the object frame (z up from the bottom) of an upright vessel → index into names."""
    out = np.full(len(p), -1)
    z = p[:, 2] - np.percentile(p[:, 2], 1)
    height = max(float(np.percentile(z, 99)), 1e-6)
    low = z < 0.33 * height
    cx, cy = _circle(p[low, :2] if low.sum() >= 10 else p[:, :2])
    r = np.hypot(p[:, 0] - cx, p[:, 1] - cy)
    bins = 24
    zi = np.clip((z / height * bins).astype(int), 0, bins - 1)
    # the body's top: the highest height whose points go all round the axis (a handle arc does not)
    sector = ((np.arctan2(p[:, 1] - cy, p[:, 0] - cx) + np.pi) / (2 * np.pi) * 16).astype(int) % 16
    cover = np.array([len(np.unique(sector[zi == i])) for i in range(bins)])
    ring = np.flatnonzero(cover >= 12)
    top_bin = int(ring.max()) if len(ring) else bins - 1
    top = (top_bin + 1) / bins * height
    # the body's radius at each height up to the top (a quantile, robust to thin appendages)
    prof = np.full(bins, np.nan)
    for i in range(top_bin + 1):
        sel = zi == i
        if sel.sum() >= 8:
            prof[i] = np.percentile(r[sel], 60)
    ok = np.isfinite(prof)
    prof = np.interp(np.arange(bins), np.flatnonzero(ok), prof[ok]) if ok.any() else np.full(bins, r.max())
    body_r = prof[zi]
    r_max = float(np.percentile(r, 90))
    wanted = [n for n in names if n in APPENDAGES]
    body = np.ones(len(p), bool)
    if wanted:
        out_of = (r > 1.08 * body_r + 0.003) | (z > top + 0.006)
        assigned: dict[str, list[np.ndarray]] = {}
        if out_of.sum() >= 10:
            from sklearn.cluster import DBSCAN

            lab = DBSCAN(eps=max(0.01, 0.06 * top), min_samples=5).fit(p[out_of]).labels_
            comps = [np.flatnonzero(out_of)[lab == c] for c in set(lab.tolist()) - {-1}]
            comps = [c for c in comps if len(c) >= 0.005 * len(p)]
            if "lid" in wanted:  # a knob above the top, on the axis
                knobs = [c for c in comps if np.median(r[c]) < 0.3 * r_max]
                if knobs:
                    assigned["lid"] = knobs
                    comps = [c for c in comps if not any(c is k for k in knobs)]
            if "spout" in wanted and comps:
                lean = [float(np.corrcoef(z[c], r[c])[0, 1]) if len(c) > 2 else -1 for c in comps]
                j = int(np.argmax(lean))
                if lean[j] > 0.3 or "handle" not in wanted:
                    assigned["spout"] = [comps.pop(j)]
            if "handle" in wanted and comps:
                assigned["handle"] = comps
            for name, cs in assigned.items():
                for c in cs:
                    out[c] = names.index(name)
                    body[c] = False
            notes.append("appendages " + ", ".join(f"{n}×{len(c)}" for n, c in assigned.items()))
        if "lid" in wanted:  # the top of the body, inside the shoulder
            cap = body & (z > 0.85 * top) & (r < 0.55 * r_max)
            out[cap] = names.index("lid")
            body &= ~cap
        height = top
    rest = [n for n in names if n not in APPENDAGES and n in VESSEL] or [
        n for n in names if n not in APPENDAGES
    ]
    if not rest:
        rest = [names[0]]
    zb = z[body]
    lab = np.full(body.sum(), names.index(rest[0]))
    chain = sorted((n for n in rest if n in VERTICAL_RANK and n != "belly"), key=VERTICAL_RANK.get)
    base = "belly" if "belly" in rest else ("label" if "label" in rest else rest[0])
    if len(chain) >= 2 or (chain and base not in chain):
        order = chain if base in chain else sorted([*chain, base], key=lambda n: VERTICAL_RANK.get(n, 1))
        t = zb / height
        rr = r[body] / max(r_max, 1e-6)
        feats = np.stack([rr], 1)
        count, means, _ = _profile(t, feats, 40)
        count = (count > 0).astype(float)
        cuts, _ = _best_cuts(count, means, len(order), min_bins=2)
        seg = np.searchsorted(np.asarray(cuts), np.clip((t * 40).astype(int), 0, 39), side="right")
        lab = np.array([names.index(n) for n in order])[seg]
        notes.append("bands " + " → ".join(order))
    else:
        lab[:] = names.index(base)
    if "sleeve" in rest:
        lab[(zb > 0.3 * height) & (zb < 0.7 * height)] = names.index("sleeve")
    if "foot" in rest:
        lab[zb < 0.08 * height] = names.index("foot")
    if "rim" in rest:
        band = max(0.1 * height, 0.008)
        lab[zb > height - band] = names.index("rim")
    if "cooking surface" in rest:  # a pan: its floor (inside and under), the wall is the rim
        floor = zb < 0.25 * height
        lab[floor] = names.index("cooking surface")
        if "rim" in rest:
            lab[~floor] = names.index("rim")
    out[body] = lab
    out[out < 0] = names.index(base) if base in names else 0
    return out


def _circle(xy: np.ndarray) -> tuple[float, float]:
    """Least-squares circle centre of (N, 2) points (Kåsa), the mean when degenerate."""
    a = np.c_[2 * xy, np.ones(len(xy))]
    b = (xy**2).sum(1)
    try:
        sol, *_ = np.linalg.lstsq(a, b, rcond=None)
        c = sol[:2]
        if np.isfinite(c).all() and np.linalg.norm(c - xy.mean(0)) < 2 * np.ptp(xy, axis=0).max():
            return float(c[0]), float(c[1])
    except np.linalg.LinAlgError:
        pass
    m = xy.mean(0)
    return float(m[0]), float(m[1])


def _flat(p: np.ndarray, normals: np.ndarray, names: list[str], notes: list[str]) -> np.ndarray | None:
    """Plates (rim, well) and books (cover, spine, pages); None when the names fit neither."""
    if {"rim", "well"} <= set(names):
        c = np.median(p[:, :2], axis=0)
        r = np.hypot(*(p[:, :2] - c).T)
        r_n = r / max(float(np.percentile(r, 99)), 1e-6)
        z = p[:, 2] - np.percentile(p[:, 2], 1)
        count, means, _ = _profile(np.clip(r_n, 0, 0.999), z[:, None] / max(np.ptp(z), 1e-6), 30)
        cuts, _ = _best_cuts((count > 0).astype(float), means, 2)
        cut = cuts[0] / 30 if cuts else 0.6
        notes.append(f"well inside {cut:.2f} of the radius")
        return np.where(r_n < cut, names.index("well"), names.index("rim"))
    if set(names) <= BOX_FACES and "cover" in names:
        out = np.full(len(p), names.index("cover"))
        side = np.abs(normals[:, 2]) < 0.5
        if "spine" in names or "pages" in names:
            # the long sides face ±y (x is the major axis); the spine is the side with more surface
            ext = p[:, 1]
            lo, hi = np.percentile(ext, 2), np.percentile(ext, 98)
            long_side = side & (np.abs(normals[:, 1]) > 0.7)
            neg = long_side & (ext < (lo + hi) / 2)
            pos = long_side & ~neg
            spine = neg if neg.sum() >= pos.sum() else pos
            rest = side & ~spine
            if "spine" in names:
                out[spine] = names.index("spine")
            if "pages" in names:
                out[rest] = names.index("pages")
        notes.append("box faces")
        return out
    return None


# ------------------------------------------------------------------------------------------ entry point
def segment_parts(
    vertices: np.ndarray,
    faces: np.ndarray,
    parts: list[str],
    up: np.ndarray | None = None,
    samples: int = 12000,
    seed: int = 0,
) -> PartSegmentation:
    """Name every face of a mesh (vertices (V, 3) m in any frame, faces (F, 3)) with one of ``parts``;
    ``up`` (3,) is the support plane's normal in the same frame (None: the mesh's least-spread axis)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    names = list(dict.fromkeys(p.strip().lower() for p in parts if p and p.strip()))
    if len(f) == 0:
        raise ValueError("the mesh has no faces")
    if len(names) <= 1:
        return PartSegmentation(np.zeros(len(f), int), names or ["whole"], "whole", ["one part"])
    rng = np.random.default_rng(seed)
    pts, fid = _sample(v, f, samples, rng)
    frame = _frame(pts, np.ones(len(pts)), up)
    q = (pts - pts.mean(0)) @ frame.T
    q[:, 2] -= np.percentile(q[:, 2], 1)
    tri = v[f]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-12)
    nq = fn[fid] @ frame.T
    lx, ly, lz = _extent(q[:, 0]), _extent(q[:, 1]), _extent(q[:, 2])
    notes: list[str] = []
    vessel_only = [n for n in names if n in VESSEL or n in APPENDAGES]
    if lz >= 0.6 * lx and len(vessel_only) == len(names):
        layout, lab = "upright", _vessel(q, names, notes, rng)
    else:
        flat = _flat(q, nq, names, notes) if lx < 1.7 * ly else None
        if flat is not None:
            layout, lab = "flat", flat
        else:
            layout = "elongated"
            vessel = [n for n in names if n in VESSEL]
            chain = [n for n in names if n not in VESSEL]
            if vessel and chain:
                chain.insert(min(names.index(vessel[0]), len(chain)), "__vessel__")
            elif vessel:
                chain = list(vessel)
                vessel = []
            t = (q[:, 0] - q[:, 0].min()) / max(np.ptp(q[:, 0]), 1e-9)
            t = np.clip(t, 0, 0.999999)
            idx = _chain(t, q[:, 1], q[:, 2], chain, notes)
            lab = np.full(len(q), -1)
            for i, name in enumerate(chain):
                sel = idx == i
                if name == "__vessel__":
                    if sel.sum() >= 10:
                        sub = _vessel(q[sel], vessel, notes, rng)
                        lab[sel] = [names.index(vessel[j]) for j in sub]
                else:
                    lab[sel] = names.index(name)
            lab[lab < 0] = 0
    # every face takes the majority label of its samples; faces without samples, the nearest sample's
    counts = np.zeros((len(f), len(names)))
    np.add.at(counts, (fid, lab), 1.0)
    labels = counts.argmax(1)
    empty = counts.sum(1) == 0
    if empty.any():
        from scipy.spatial import cKDTree

        cent = tri.mean(1)
        _, nn = cKDTree(pts).query(cent[empty])
        labels[empty] = lab[nn]
    return PartSegmentation(labels.astype(int), names, layout, notes)
