"""planner.arrays: row selection by np.take / np.compress and row writes through a view give
what NumPy's advanced indexing gives, bit for bit, and refuse what it refuses."""

import numpy as np
import pytest

from planner.arrays import put_rows, row_norms, take_rows
from planner.spatial import mapped_zeros


@pytest.mark.parametrize("shape", [(50, 2), (50, 3), (50, 4), (50,), (50, 4, 2)])
def test_take_rows_is_advanced_indexing(shape):
    rng = np.random.default_rng(0)
    a = rng.normal(size=shape)
    a0 = a.copy()
    ids = rng.integers(-50, 50, 80)  # repeats and negative ids, as a[ids] takes them
    mask = rng.random(50) < 0.4
    for sel in (ids, mask, ids[:0], np.zeros(50, bool), 7):
        got, want = take_rows(a, sel), a[sel]
        assert got.shape == want.shape and np.array_equal(got, want)
    got = take_rows(a, ids)
    got[...] = 0.0  # a copy, never a view of a
    assert np.array_equal(a, a0)


def test_take_rows_refuses_what_indexing_refuses():
    a = np.zeros((5, 2))
    with pytest.raises(IndexError, match="does not match the 5 rows"):
        take_rows(a, np.ones(4, bool))  # np.compress alone would take it as a prefix
    with pytest.raises(IndexError):
        take_rows(a, np.array([5]))


@pytest.mark.parametrize("make", [np.zeros, mapped_zeros])
def test_put_rows_is_advanced_assignment(make):
    rng = np.random.default_rng(1)
    a = make((200_000, 3))  # mapped_zeros: the graph's own edge storage (>= 4 MB)
    a[:] = rng.normal(size=a.shape)
    b = a.copy()
    ids = rng.choice(a.shape[0], 5000, replace=False)
    v = rng.normal(size=(5000, 3))
    put_rows(a, ids, v)
    b[ids] = v
    assert np.array_equal(a, b)
    put_rows(a, ids[:10], np.nan)  # broadcast, as a[ids] = nan
    b[ids[:10]] = np.nan
    assert np.array_equal(a, b, equal_nan=True)
    # not C-contiguous, or a mask: advanced indexing itself
    t = np.zeros((3, 10)).T
    put_rows(t, np.array([1, 4]), [[1.0, 2.0, 3.0]])
    assert np.array_equal(t[[1, 4]], [[1.0, 2.0, 3.0]] * 2) and t.sum() == 12.0
    m = np.zeros((4, 2))
    put_rows(m, np.array([True, False, True, False]), 5.0)
    assert np.array_equal(m[:, 0], [5.0, 0.0, 5.0, 0.0])


@pytest.mark.parametrize("shape", [(1000, 2), (1000, 3), (7, 5, 3), (4,)])
def test_row_norms_is_numpys_norm(shape):
    rng = np.random.default_rng(2)
    d = rng.normal(size=shape) * rng.uniform(1e-3, 1e3, size=shape[:-1] + (1,))
    got = row_norms(d)
    assert np.array_equal(got, np.linalg.norm(d, axis=-1))
    assert np.array_equal(got, np.sqrt(np.sum(d * d, axis=-1)))
