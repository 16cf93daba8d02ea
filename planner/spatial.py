"""A growable spatial index for ball and nearest-neighbour queries.

**Choice**: a ``scipy.spatial.cKDTree`` over the first ``m`` points plus an unindexed tail of
the points added since, searched by brute force; the tree is rebuilt over all points when the
tail outgrows ``max(min_tail, tail_frac * m)``. The tree rebuilds form a geometric series, so
insertion costs ``O(log n)`` amortised, and a query costs a tree query (``O(log n + k)``, C code)
plus one vectorised scan of a tail of at most ``tail_frac`` of the points. Rebuilds happen
at query time, so an index that is queried rarely is rebuilt rarely. This keeps 10^5 nodes
(and the 10^6 edges of their neighbour sets, indexed by midpoint) cheap without writing a
dynamic tree in Python; a uniform grid would need a cell size tied to the shrinking RRTX radius.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["PointIndex"]


class PointIndex:
    """Points ``(n, k)`` with ids ``0..n-1`` in insertion order.

    Args:
      dim: dimension ``k`` of the points.
      min_tail: tail size below which the tree is never rebuilt.
      tail_frac: the tree is rebuilt when the tail exceeds this fraction of the tree's points.
    """

    def __init__(self, dim: int, min_tail: int = 256, tail_frac: float = 0.25):
        self.dim = dim
        self.min_tail = min_tail
        self.tail_frac = tail_frac
        self._pts = np.empty((1024, dim))
        self.n = 0
        self._tree: cKDTree | None = None
        self._m = 0  # number of points in the tree

    @property
    def points(self) -> np.ndarray:
        return self._pts[: self.n]

    def add(self, pts: np.ndarray) -> None:
        """Append points ``(j, k)`` (or one point ``(k,)``); their ids continue from ``n``."""
        pts = np.atleast_2d(np.asarray(pts, dtype=float))
        j = pts.shape[0]
        if self.n + j > self._pts.shape[0]:
            cap = max(2 * self._pts.shape[0], self.n + j)
            new = np.empty((cap, self.dim))
            new[: self.n] = self._pts[: self.n]
            self._pts = new
        self._pts[self.n : self.n + j] = pts
        self.n += j

    def _refresh(self) -> None:
        # Rebuild lazily, at query time: an index that is rarely queried (edge midpoints,
        # asked only when obstacles move) is then rebuilt rarely too.
        if self.n - self._m > max(self.min_tail, self.tail_frac * self._m):
            self._tree = cKDTree(self._pts[: self.n].copy())
            self._m = self.n

    def query_ball(self, x: np.ndarray, r: float) -> np.ndarray:
        """Ids of the points within ``r`` of ``x (k,)`` (sorted ascending)."""
        self._refresh()
        x = np.asarray(x, dtype=float)
        parts = []
        if self._tree is not None:
            parts.append(np.asarray(self._tree.query_ball_point(x, r), dtype=np.int64))
        tail = self._pts[self._m : self.n]
        if tail.shape[0]:
            d2 = np.sum((tail - x) ** 2, axis=1)
            parts.append(np.flatnonzero(d2 <= r * r) + self._m)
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
            bd, best = self._tree.query(x)
            best = int(best)
        tail = self._pts[self._m : self.n]
        if tail.shape[0]:
            d2 = np.sum((tail - x) ** 2, axis=1)
            i = int(np.argmin(d2))
            if np.sqrt(d2[i]) < bd:
                best, bd = i + self._m, float(np.sqrt(d2[i]))
        return best, float(bd)
