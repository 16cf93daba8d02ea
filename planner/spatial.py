"""A spatial index for ball and nearest-neighbour queries over points that come and go.

**Choice**: a ``scipy.spatial.cKDTree`` over the points present at its last build plus an
unindexed *tail* of the points inserted since, searched by brute force. Points are named by
integer ids, which the planner reuses: an id can be removed (a retired node, a culled edge)
and inserted again with new coordinates. The tree is never edited; its entries whose
coordinates are no longer current (removed or re-inserted since the build) are *stale* and
filtered out of its answers. The tree is rebuilt over the current points when the tail and the
stale entries together outgrow ``max(min_tail, tail_frac * m)`` (``m`` points in the tree), so
rebuilds form a geometric series while the set grows (``O(log n)`` amortised per insertion), and
a set of constant size that keeps changing (a receding horizon) is rebuilt once per
``tail_frac`` of its points replaced. A query is a C tree query plus one vectorised scan of the
tail. Rebuilds happen at query time, so an index that is queried rarely is rebuilt rarely too.
This keeps 10^5 nodes (and the 10^6 edges of their neighbour sets, indexed by midpoint) cheap
without a dynamic tree in Python; a uniform grid would need a cell size tied to the shrinking
RRTX radius.
"""

from __future__ import annotations

import math
import mmap

import numpy as np
from scipy.spatial import cKDTree

from planner.arrays import put_rows, take_rows

__all__ = ["PointIndex", "grow_mapped", "mapped_zeros"]

#: Arrays of at least this many bytes that the graph grows into are anonymous mappings of the
#: kernel's base page size (:func:`mapped_zeros`).
MAPPED_MIN_BYTES = 1 << 22


def mapped_zeros(shape, dtype=float) -> np.ndarray:
    """A zeroed array of ``shape`` in its own private anonymous mapping, of at least
    ``MAPPED_MIN_BYTES`` (smaller ones are ``np.zeros``): the storage of the graph's edge
    arrays and of this index, which grow to hundreds of megabytes and are written once, in
    order.

    NumPy asks the kernel for transparent huge pages on every allocation of 4 MB or more, and
    on the development machine (a virtual machine) a first touch of fresh memory then costs
    about four times the system time it costs in 4 KB pages: growing the static Hotel graph
    to 20,000 nodes (2.3 M edges) spent 0.91 s in the kernel against 0.24 s with NumPy's hint
    off, of 1.6 s in all. A mapping of the base page size is also zero until written, and
    capacity never written is never backed by memory. The array owns nothing: it keeps its
    mapping alive as its base and frees it with it."""
    dtype = np.dtype(dtype)
    count = math.prod(shape) if isinstance(shape, tuple) else int(shape)
    if count * dtype.itemsize < MAPPED_MIN_BYTES or not hasattr(mmap, "MAP_ANONYMOUS"):
        return np.zeros(shape, dtype)  # (and where the platform has no anonymous mappings)
    buf = mmap.mmap(-1, count * dtype.itemsize, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    return np.frombuffer(buf, dtype=dtype, count=count).reshape(shape)


def _mapping(a: np.ndarray) -> mmap.mmap | None:
    """The anonymous mapping :func:`mapped_zeros` made for ``a`` (at the end of its chain of
    bases), or ``None``."""
    base = a
    while isinstance(base, np.ndarray):
        base = base.base
    if isinstance(base, memoryview):  # (np.frombuffer's base: a view of the mapping)
        base = base.obj
    return base if isinstance(base, mmap.mmap) else None


def grow_mapped(store, key, rows: int, used: int) -> None:
    """Grow the array ``store[key]`` (``vars(owner)`` and an attribute name, or a list and an
    index) along its first axis to ``rows`` rows, keeping at least its first ``used`` rows;
    the new rows are zero.

    An array of :func:`mapped_zeros` grows in place: its mapping is resized (``mremap`` on
    Linux, which moves page-table entries, not data), so its written pages are neither copied
    nor touched again. Growing the static Hotel graph to 20,000 nodes (2.3 M edges, arrays of
    hundreds of megabytes) by copying into fresh mappings instead took 181,000 page faults
    against 106,000, and 1.64 s against 1.39 s (docs/rrtx.md). The mapping can only be resized
    while no other array views it; where one does (a caller holding a slice), or where the
    platform cannot resize, the first ``used`` rows are copied into a fresh
    :func:`mapped_zeros` array instead."""
    a = store[key]
    shape = (int(rows),) + a.shape[1:]
    dtype = a.dtype
    buf = _mapping(a)
    if buf is not None and a.flags.c_contiguous and a.nbytes == len(buf):
        old_shape = a.shape
        store[key] = None
        del a  # (the last view of the mapping: its buffer is released)
        try:
            buf.resize(math.prod(shape) * dtype.itemsize)
        except (BufferError, OSError, SystemError, TypeError, ValueError):
            a = np.frombuffer(buf, dtype=dtype).reshape(old_shape)  # unchanged: copy below
        else:
            store[key] = np.frombuffer(buf, dtype=dtype).reshape(shape)
            return
    new = mapped_zeros(shape, dtype)
    new[:used] = a[:used]
    store[key] = new


class PointIndex:
    """Points of dimension ``k`` named by ids ``0..n-1``; an id is present or free.

    Args:
      dim: dimension ``k`` of the points.
      min_tail: the tree is never rebuilt while its tail and stale entries are fewer.
      tail_frac: the tree is rebuilt when they exceed this fraction of the tree's points.
    """

    def __init__(self, dim: int, min_tail: int = 256, tail_frac: float = 0.25):
        self.dim = dim
        self.min_tail = min_tail
        self.tail_frac = tail_frac
        cap = 1024
        self._pts = mapped_zeros((cap, dim))
        self._alive = mapped_zeros(cap, bool)
        self._fresh = mapped_zeros(cap, bool)  # the tree holds the id's current coordinates
        self._in_tail = mapped_zeros(cap, bool)
        self.n = 0  # ids below n have been used
        self._tree: cKDTree | None = None
        self._tree_ids = np.zeros(0, dtype=np.int64)
        self._tail = np.zeros(cap, dtype=np.int64)
        self._n_tail = 0
        self._n_stale = 0

    @property
    def points(self) -> np.ndarray:
        """Coordinates ``(n, k)`` by id (rows of free ids are meaningless)."""
        return self._pts[: self.n]

    @property
    def present(self) -> np.ndarray:
        """``(n,)`` bool: which ids hold a point."""
        return self._alive[: self.n]

    def _reserve(self, n: int) -> None:
        cap = self._pts.shape[0]
        if n <= cap:
            return
        while cap < n:
            cap *= 4  # (an edge index holds millions of points)
        for name in ("_pts", "_alive", "_fresh", "_in_tail"):
            grow_mapped(vars(self), name, cap, self.n)

    def add(self, pts: np.ndarray) -> np.ndarray:
        """Append points ``(j, k)`` (or one point ``(k,)``) under new ids ``n..n+j-1``."""
        pts = np.atleast_2d(np.asarray(pts, dtype=float))
        ids = np.arange(self.n, self.n + pts.shape[0])
        self.insert(ids, pts)
        return ids

    def insert(self, ids: np.ndarray, pts: np.ndarray) -> None:
        """Put points ``(j, k)`` under the ids ``(j,)`` (new ids, or free ones being reused;
        a present id moves to the new coordinates)."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        pts = np.asarray(pts, dtype=float).reshape(ids.size, self.dim)
        if ids.size == 0:
            return
        top = int(ids.max()) + 1
        self._reserve(top)
        self.n = max(self.n, top)
        put_rows(self._pts, ids, pts)
        self._alive[ids] = True
        self._drop_from_tree(ids)
        new = ids[~self._in_tail[ids]]
        if new.size:
            need = self._n_tail + new.size
            if need > self._tail.shape[0]:
                grow_mapped(vars(self), "_tail", max(need, 2 * self._tail.shape[0]), self._n_tail)
            self._tail[self._n_tail : need] = new
            self._n_tail = need
            self._in_tail[new] = True

    def remove(self, ids: np.ndarray) -> None:
        """Free the ids ``(j,)`` (present ones)."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        if ids.size == 0:
            return
        self._alive[ids] = False
        self._drop_from_tree(ids)

    def _drop_from_tree(self, ids: np.ndarray) -> None:
        stale = ids[self._fresh[ids]]
        if stale.size:
            self._fresh[stale] = False
            self._n_stale += int(stale.size)

    def _refresh(self) -> None:
        # Rebuild lazily, at query time: an index that is rarely queried (edge midpoints,
        # asked only when obstacles move) is then rebuilt rarely too.
        m = self._tree_ids.size
        if self._n_tail + self._n_stale > max(self.min_tail, self.tail_frac * m):
            ids = np.flatnonzero(self._alive[: self.n])
            self._tree = cKDTree(take_rows(self._pts, ids)) if ids.size else None
            self._tree_ids = ids
            self._fresh[: self.n] = False
            self._fresh[ids] = True
            self._in_tail[self._tail[: self._n_tail]] = False
            self._n_tail = 0
            self._n_stale = 0

    def _tail_ids(self) -> np.ndarray:
        tail = self._tail[: self._n_tail]
        return tail[self._alive[tail]]

    def query_ball(self, x: np.ndarray, r: float) -> np.ndarray:
        """Ids of the points within ``r`` of ``x (k,)`` (sorted ascending)."""
        self._refresh()
        x = np.asarray(x, dtype=float)
        parts = []
        if self._tree is not None:
            hit = self._tree_ids[np.asarray(self._tree.query_ball_point(x, r), dtype=np.int64)]
            parts.append(hit[self._fresh[hit]] if self._n_stale else hit)
        tail = self._tail_ids()
        if tail.size:
            d2 = np.sum((self._pts[tail] - x) ** 2, axis=1)
            parts.append(tail[d2 <= r * r])
        if not parts:
            return np.zeros(0, dtype=np.int64)
        out = np.concatenate(parts)
        out.sort()
        return out

    def nearest(self, x: np.ndarray) -> tuple[int, float]:
        """Id and distance of the point nearest to ``x``; ``(-1, inf)`` when empty."""
        self._refresh()
        x = np.asarray(x, dtype=float)
        best, bd = -1, np.inf
        if self._tree is not None:
            best, bd = self._tree_nearest(x)
        tail = self._tail_ids()
        if tail.size:
            d2 = np.sum((self._pts[tail] - x) ** 2, axis=1)
            i = int(np.argmin(d2))
            if np.sqrt(d2[i]) < bd:
                best, bd = int(tail[i]), float(np.sqrt(d2[i]))
        return best, float(bd)

    # -- batched queries (one call for a whole batch of query points) ----------------------
    def nearest_many(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ids ``(j,)`` and distances ``(j,)`` of the points nearest to each row of
        ``X (j, k)`` (``-1`` and ``inf`` when the index is empty), one tree query for all rows.
        Ties may resolve differently from :meth:`nearest` (either nearest point is right)."""
        self._refresh()
        X = np.asarray(X, dtype=float).reshape(-1, self.dim)
        j = X.shape[0]
        best = np.full(j, -1, dtype=np.int64)
        bd = np.full(j, np.inf)
        m = self._tree_ids.size
        if self._tree is not None and j:
            # stale entries may come first: ask for a few, take the first current one, and
            # fall back to the one-point query for the rare rows whose few are all stale
            k = min(m, 1 if self._n_stale == 0 else 8)
            d, i = self._tree.query(X, k=k)
            d, i = d.reshape(j, k), i.reshape(j, k)
            ok = i < m
            ids = np.where(ok, self._tree_ids[np.where(ok, i, 0)], -1)
            fresh = ok & self._fresh[np.maximum(ids, 0)]
            has = fresh.any(axis=1)
            first = np.argmax(fresh, axis=1)
            rows = np.flatnonzero(has)
            best[rows] = ids[rows, first[rows]]
            bd[rows] = d[rows, first[rows]]
            for r in np.flatnonzero(~has).tolist():
                best[r], bd[r] = self._tree_nearest(X[r])
        tail = self._tail_ids()
        if tail.size and j:
            # a throw-away tree over the tail (at most a fifth of the points) for all rows
            dt, i = cKDTree(self._pts[tail]).query(X, k=1)
            closer = dt < bd
            best[closer] = tail[i[closer]]
            bd[closer] = dt[closer]
        return best, bd

    def _tree_nearest(self, x: np.ndarray) -> tuple[int, float]:
        """The current tree point nearest to ``x`` (the tree part of :meth:`nearest`)."""
        m = self._tree_ids.size
        k = 1
        while True:
            d, i = self._tree.query(x, k=k)
            d, i = np.atleast_1d(d), np.atleast_1d(i)
            ok = i < m
            ids = self._tree_ids[i[ok]]
            fresh = self._fresh[ids]
            if np.any(fresh):
                j = int(np.argmax(fresh))
                return int(ids[j]), float(d[ok][j])
            if k >= m:
                return -1, np.inf
            k = min(4 * k, m)

    def pairs_within(self, X: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """Every (query row, point) pair within ``r``: ``rows (p,)`` indexing ``X (j, k)`` and
        ``ids (p,)``, sorted by row and then id: the pairs of ``query_ball`` for every row,
        found by one dual-tree query (a tree over ``X`` against the index's)."""
        self._refresh()
        X = np.asarray(X, dtype=float).reshape(-1, self.dim)
        j = X.shape[0]
        rows_p, ids_p = [], []
        qt = cKDTree(X) if j else None
        if self._tree is not None and j:
            sd = qt.sparse_distance_matrix(self._tree, r, output_type="ndarray")
            rows = sd["i"].astype(np.int64)
            hit = self._tree_ids[sd["j"]]
            if self._n_stale:
                keep = self._fresh[hit]
                hit, rows = hit[keep], rows[keep]
            rows_p.append(rows)
            ids_p.append(hit)
        tail = self._tail_ids()
        if tail.size and j:
            sd = qt.sparse_distance_matrix(cKDTree(self._pts[tail]), r, output_type="ndarray")
            rows_p.append(sd["i"].astype(np.int64))
            ids_p.append(tail[sd["j"]])
        if not rows_p:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        rows, ids = np.concatenate(rows_p), np.concatenate(ids_p)
        # one sort of the unique keys row * n + id (ids < n) orders as a lexsort by (row,
        # id) does, at about half its cost
        order = np.argsort(rows * max(self.n, 1) + ids)
        return rows[order], ids[order]
