"""The growable spatial index against brute force."""

import mmap
import sys

import numpy as np

from planner.spatial import MAPPED_MIN_BYTES, PointIndex, _mapping, grow_mapped, mapped_zeros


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


def test_ids_removed_and_reused_match_brute_force():
    """Points leave and come back under the same ids with new coordinates (the planner's
    reused storage): ball and nearest queries see exactly the present points."""
    rng = np.random.default_rng(3)
    idx = PointIndex(3, min_tail=16, tail_frac=0.25)
    pts = np.full((600, 3), np.nan)
    present = np.zeros(600, dtype=bool)
    ids = np.arange(200)
    pts[ids] = rng.uniform(0, 10, (200, 3))
    idx.insert(ids, pts[ids])
    present[ids] = True
    for step in range(120):
        gone = rng.choice(np.flatnonzero(present), size=int(rng.integers(0, 8)), replace=False)
        idx.remove(gone)
        present[gone] = False
        free = np.flatnonzero(~present)
        new = rng.choice(free, size=int(rng.integers(0, 9)), replace=False)
        pts[new] = rng.uniform(0, 10, (new.size, 3))
        idx.insert(new, pts[new])
        present[new] = True
        if step % 3 == 0:  # a present point moves (re-inserted under its id)
            mv = rng.choice(np.flatnonzero(present), size=2, replace=False)
            pts[mv] = rng.uniform(0, 10, (2, 3))
            idx.insert(mv, pts[mv])
        q = rng.uniform(0, 10, 3)
        have = np.flatnonzero(present)
        d = np.linalg.norm(pts[have] - q, axis=1)
        np.testing.assert_array_equal(idx.query_ball(q, 2.0), have[d <= 2.0])
        j, dj = idx.nearest(q)
        assert dj == d.min() and j == have[np.argmin(d)]
        np.testing.assert_array_equal(np.flatnonzero(idx.present), have)


def _brute_pairs(pts, present, Q, r):
    have = np.flatnonzero(present)
    d = np.linalg.norm(Q[:, None, :] - pts[have][None], axis=2)
    rows, cols = np.nonzero(d <= r)
    return rows, have[cols], d


def test_batched_queries_match_brute_force_with_stale_entries_and_a_tail():
    """``nearest_many`` and ``pairs_within`` (one call for many query points) against brute
    force while ids leave, come back with new coordinates and a tail waits unindexed."""
    rng = np.random.default_rng(4)
    idx = PointIndex(3, min_tail=16, tail_frac=0.25)
    pts = np.full((900, 3), np.nan)
    present = np.zeros(900, dtype=bool)
    for _ in range(40):
        free = np.flatnonzero(~present)
        new = rng.choice(free, size=int(rng.integers(5, 30)), replace=False)
        pts[new] = rng.uniform(0, 10, (new.size, 3))
        idx.insert(new, pts[new])
        present[new] = True
        gone = rng.choice(np.flatnonzero(present), size=int(rng.integers(0, 6)), replace=False)
        idx.remove(gone)
        present[gone] = False
        Q = rng.uniform(0, 10, (int(rng.integers(1, 60)), 3))
        rows, ids, d = _brute_pairs(pts, present, Q, 1.7)
        got_rows, got_ids = idx.pairs_within(Q, 1.7)
        np.testing.assert_array_equal(got_rows, rows)  # row-major: rows, then ids ascending
        np.testing.assert_array_equal(got_ids, ids)
        j, dj = idx.nearest_many(Q)
        np.testing.assert_array_equal(dj, d.min(axis=1))
        have = np.flatnonzero(present)
        np.testing.assert_array_equal(
            np.linalg.norm(pts[j] - Q, axis=1), d.min(axis=1)
        )  # a nearest point (ties: any of them)
        assert np.all(present[j]) and set(j.tolist()) <= set(have.tolist())


def test_batched_queries_on_an_empty_index():
    idx = PointIndex(2)
    rows, ids = idx.pairs_within(np.zeros((3, 2)), 1.0)
    assert rows.size == 0 and ids.size == 0
    j, dj = idx.nearest_many(np.zeros((3, 2)))
    np.testing.assert_array_equal(j, [-1, -1, -1])
    assert np.all(np.isinf(dj))


def test_mapped_zeros_are_zero_writable_arrays_of_the_asked_shape():
    big = MAPPED_MIN_BYTES // 8 + 3  # float64 values: one mapping
    for shape, dtype in (((big,), np.float64), ((4, big), np.float64), ((big, 2), np.int64)):
        a = mapped_zeros(shape, dtype)
        assert a.shape == shape and a.dtype == dtype and a.flags.c_contiguous
        assert isinstance(_mapping(a), mmap.mmap) and not a.any()
        a[-1] = 7
        a[0] = 1
        b = a.copy()  # an ordinary array with the same values
        np.testing.assert_array_equal(b, a)
        assert b.sum() == 8 * (a.size // a.shape[0])
    small = mapped_zeros(10, bool)  # under the threshold: np.zeros
    assert small.base is None and small.dtype == bool and not small.any()


def test_grow_mapped_keeps_the_rows_zeroes_the_new_ones_and_resizes_the_mapping_in_place():
    rows = MAPPED_MIN_BYTES // 32 + 5  # (rows, 4) float64: one mapping
    store = {"a": mapped_zeros((rows, 4))}
    values = np.random.default_rng(0).normal(size=(rows, 4))
    store["a"][:] = values
    buf = _mapping(store["a"])
    grow_mapped(store, "a", 4 * rows, rows)
    a = store["a"]
    assert a.shape == (4 * rows, 4) and a.dtype == np.float64 and a.flags.c_contiguous
    np.testing.assert_array_equal(a[:rows], values)
    assert not a[rows:].any()
    if sys.platform.startswith("linux"):  # (mremap)
        assert _mapping(a) is buf  # grown in place: no copy into a fresh mapping
    # a list and an index, as the graph's four bounding-box arrays
    boxes = [mapped_zeros(rows), mapped_zeros(rows)]
    boxes[1][-1] = 3.0
    grow_mapped(boxes, 1, 2 * rows, rows)
    assert boxes[1].shape == (2 * rows,) and boxes[1][rows - 1] == 3.0 and boxes[1][rows] == 0


def test_grow_mapped_copies_where_another_view_holds_the_mapping_and_for_small_arrays():
    n = MAPPED_MIN_BYTES // 8 + 1
    store = {"a": mapped_zeros(n, np.int64)}
    store["a"][:] = np.arange(n)
    held = store["a"][:10]  # a caller's slice: the mapping cannot move under it
    grow_mapped(store, "a", 2 * n, n - 1)
    assert _mapping(store["a"]) is not _mapping(held)
    np.testing.assert_array_equal(store["a"][: n - 1], np.arange(n - 1))
    assert not store["a"][n - 1 :].any()  # rows from ``used`` on are not copied
    np.testing.assert_array_equal(held, np.arange(10))  # the old view still reads its data
    store["a"][:10] = -1
    np.testing.assert_array_equal(held, np.arange(10))
    small = {"b": np.arange(6).reshape(3, 2)}  # an np.zeros-sized array: copied
    grow_mapped(small, "b", 5, 3)
    np.testing.assert_array_equal(small["b"], [[0, 1], [2, 3], [4, 5], [0, 0], [0, 0]])
