"""The growable spatial index against brute force."""

import numpy as np

from planner.spatial import PointIndex


def test_ball_and_nearest_match_brute_force_while_growing():
    rng = np.random.default_rng(0)
    idx = PointIndex(3, min_tail=16, tail_frac=0.25)
    pts = rng.uniform(0, 10, size=(3000, 3))
    for k in range(0, 3000, 37):
        idx.add(pts[k : k + 37])
        q = rng.uniform(0, 10, size=3)
        have = pts[: idx.n]
        d = np.linalg.norm(have - q, axis=1)
        np.testing.assert_array_equal(idx.query_ball(q, 1.5), np.flatnonzero(d <= 1.5))
        j, dj = idx.nearest(q)
        assert dj == d.min() and d[j] == d.min()
    assert idx.n == 3000


def test_empty_index():
    idx = PointIndex(2)
    assert idx.query_ball(np.zeros(2), 1.0).size == 0
    assert idx.nearest(np.zeros(2)) == (-1, float("inf"))


def test_hundred_thousand_points():
    """10^5 nodes (the brief's scale): queries stay exact after the geometric rebuilds."""
    rng = np.random.default_rng(2)
    idx = PointIndex(3)
    pts = rng.uniform(0, 30, size=(100_000, 3))
    for k in range(0, 100_000, 5000):
        idx.add(pts[k : k + 5000])
    for q in rng.uniform(0, 30, size=(20, 3)):
        d = np.linalg.norm(pts - q, axis=1)
        np.testing.assert_array_equal(idx.query_ball(q, 1.0), np.flatnonzero(d <= 1.0))
        assert idx.nearest(q)[1] == d.min()
