"""Region density: ``Region.thinned`` keeps one point per voxel and the dense region's summary."""

import numpy as np

from services.common.geometry import OBB
from services.grounder.region import Region


def _dense_square(step=0.0005, side=0.05):
    g = np.arange(0, side, step) + step / 2
    xy = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    p = np.c_[xy, np.full(len(xy), 0.6)]
    n = np.tile([0.0, 0.0, -1.0], (len(p), 1))
    return Region(p, n, np.arange(10), p.mean(axis=0), OBB.from_points(p), side * side)


def test_one_point_per_voxel_and_the_dense_summary_kept():
    r = _dense_square()  # 100 × 100 points, 0.5 mm apart, on a 5 cm square facing the camera
    t = r.thinned(0.002)
    assert len(r.points) == 10_000 and len(t.points) == 25 * 25  # one per 2 mm cell of the square
    keys = np.floor(t.points / 0.002).astype(int)
    assert len(np.unique(keys, axis=0)) == len(t.points)
    # each kept point is its cell's first point in the region's order
    dense_keys = np.floor(r.points / 0.002).astype(int)
    for p, k in zip(t.points, keys, strict=True):
        first = np.flatnonzero((dense_keys == k).all(axis=1))[0]
        assert np.array_equal(p, r.points[first])
    assert t.area == r.area and np.array_equal(t.centroid, r.centroid) and t.obb is r.obb
    assert np.array_equal(t.triangle_ids, r.triangle_ids) and t.stats["points_dense"] == 10_000
    assert np.array_equal(t.normals, np.tile([0.0, 0.0, -1.0], (len(t.points), 1)))
    assert r.thinned(0.0) is r
