"""Graph storage of RRTX: growable node and edge arrays and the neighbour sets.

The graph is private to its planner (``RRTX._graph``, as OMPL keeps a planner's graph in
members ending in ``_``); tests, benchmarks and the viewer read it through ``RRTX.snapshot()``,
as OMPL's planners export ``PlannerData``. Arrays are allocated with spare capacity and doubled
when full, so only the first ``n`` node rows and ``m`` edge rows are valid.

Per node ``v``: its state, ``g``, ``lmc``, parent and parent edge, queue membership, orphan flag
(in ``V_c``), children, and the neighbour sets as lists of edge ids: ``N+(v)`` = the live edges
with tail ``v``, ``N-(u)`` = the live edges with head ``u``. Per directed edge ``e = (v -> u)``
(child side ``v`` = tail, parent side ``u`` = head): its length ``d(v, u)``, its PDI, whether a
static obstacle or a pedestrian blocks it, its current cost (``inf`` while blocked, the length
kept for when the obstacle goes away), and whether it is an *original* edge of ``v``
(``N0+(v)``, never culled) or a *running* one (``Nr+(v)``). Every edge also stores its spatial
segment in a canonical order (older node first) and that segment's bounding box.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from planner.spatial import PointIndex

__all__ = ["Graph", "index_union"]

INF = math.inf


def index_union(parts: Iterable[np.ndarray], size: int) -> np.ndarray:
    """Sorted union of index arrays below ``size`` (a mask: cheaper than ``np.unique``)."""
    mask = np.zeros(size, dtype=bool)
    for a in parts:
        mask[a] = True
    return np.flatnonzero(mask)


class Graph:
    """The nodes, edges and neighbour sets of an RRTX graph in ``dim``-dimensional states.

    Node fields (arrays of the node capacity; rows ``:n`` valid):
      states: ``(cap, dim)`` states (``(x, y)`` or ``(x, y, t)``).
      g, lmc: ``(cap,)`` cost-to-goal and look-ahead cost (``inf`` when unknown).
      parent, parent_edge: ``(cap,)`` int64, the parent node and the edge to it (-1: none).
      in_queue, queue_version: ``(cap,)`` whether the node is in Q, and the version of its
        latest heap entry (older entries are stale: the heap deletes lazily).
      orphan: ``(cap,)`` bool, the node is in the orphan set ``V_c``.
      max_running: ``(cap,)`` the longest live running out-edge (0 if none): a cull at a ball
        radius at least this long has nothing to drop.
      children: per node, the set of its children.
      out_edges: per node ``v``, the edge ids of ``N+(v)`` (exact: out-edges die only by culls
        of ``v`` itself, which rewrite the list).
      in_edges: per node ``u``, the edge ids of ``N-(u)``, possibly with dead ids that culls at
        the tails left behind (dropped by :meth:`n_minus`).
      node_index: the nodes' embedded states (ball and nearest-neighbour queries).

    Edge fields (arrays of the edge capacity; rows ``:m`` valid):
      tail, head: ``(cap,)`` int64 end nodes of ``tail -> head``.
      length: ``(cap,)`` ``d(tail, head)``, kept while blocked (0 for waiting at the goal).
      spatial_length: ``(cap,)`` length of the spatial projection.
      waiting: ``(cap,)`` bool, a zero-cost wait between root copies at the goal.
      pdi: ``(cap,)`` path danger index of the spatial segment.
      static_hits: ``(cap,)`` int32, the number of static obstacles the edge touches.
      human_hit: ``(cap,)`` bool, a pedestrian rectangle touches the edge.
      cost: ``(cap,)`` ``length (1 + pdi)``, ``inf`` while blocked.
      original: ``(cap,)`` bool, in ``N0+(tail)`` (else in ``Nr+(tail)``).
      alive: ``(cap,)`` bool, not culled.
      segment: ``(cap, 4)`` the canonical spatial segment ``(a, b)`` (older node first).
      box: ``(4, cap)`` its bounding box, rows ``x_lo, y_lo, x_hi, y_hi`` (contiguous rows:
        every tick scans them).
      edge_index: the segments' midpoints (range queries around obstacles).
      max_spatial_length: the longest spatial segment so far (pads midpoint range queries).
      topology: bumped whenever the live edge set changes (a cache key).
      pdi_edges: ids of edges with a nonzero PDI (those the next re-costing must reset).
      human_edges: ids of edges blocked by pedestrians (those the next blocking must reset).
    """

    def __init__(self, dim: int, node_capacity: int = 1024, edge_capacity: int = 4096):
        self.dim = dim
        self.n = 0
        cap = node_capacity
        self.states = np.empty((cap, dim))
        self.g = np.full(cap, INF)
        self.lmc = np.full(cap, INF)
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.parent_edge = np.full(cap, -1, dtype=np.int64)
        self.in_queue = np.zeros(cap, dtype=bool)
        self.queue_version = np.zeros(cap, dtype=np.int64)
        self.orphan = np.zeros(cap, dtype=bool)
        self.max_running = np.zeros(cap)
        self.children: list[set[int]] = []
        self.out_edges: list[list[int]] = []
        self.in_edges: list[list[int]] = []
        self._out_arr: list[np.ndarray | None] = []  # cached np.array(out_edges[v])
        self._in_arr: list[np.ndarray | None] = []  # cached np.array(in_edges[v])
        self.node_index = PointIndex(dim)

        self.m = 0
        ecap = edge_capacity
        self.tail = np.empty(ecap, dtype=np.int64)
        self.head = np.empty(ecap, dtype=np.int64)
        self.length = np.empty(ecap)
        self.spatial_length = np.empty(ecap)
        self.waiting = np.zeros(ecap, dtype=bool)
        self.pdi = np.zeros(ecap)
        self.static_hits = np.zeros(ecap, dtype=np.int32)
        self.human_hit = np.zeros(ecap, dtype=bool)
        self.cost = np.empty(ecap)
        self.original = np.zeros(ecap, dtype=bool)
        self.alive = np.zeros(ecap, dtype=bool)
        self.segment = np.empty((ecap, 4))
        self.box = np.empty((4, ecap))
        self.edge_index = PointIndex(2)
        self.max_spatial_length = 0.0
        self.topology = 0
        self.pdi_edges = np.zeros(0, dtype=np.int64)
        self.human_edges = np.zeros(0, dtype=np.int64)

    # -- growth --------------------------------------------------------------------------------
    def _grow_nodes(self) -> None:
        cap = 2 * self.states.shape[0]
        n = self.n
        for name, fill, dtype in (
            ("g", INF, float),
            ("lmc", INF, float),
            ("parent", -1, np.int64),
            ("parent_edge", -1, np.int64),
            ("in_queue", False, bool),
            ("queue_version", 0, np.int64),
            ("orphan", False, bool),
            ("max_running", 0.0, float),
        ):
            a = np.full(cap, fill, dtype=dtype)
            a[:n] = getattr(self, name)[:n]
            setattr(self, name, a)
        x = np.empty((cap, self.dim))
        x[:n] = self.states[:n]
        self.states = x

    def _grow_edges(self, need: int) -> None:
        cap = self.tail.shape[0]
        while cap < need:
            cap *= 2
        m = self.m
        for name in (
            "tail",
            "head",
            "length",
            "spatial_length",
            "waiting",
            "pdi",
            "static_hits",
            "human_hit",
            "cost",
            "original",
            "alive",
        ):
            old = getattr(self, name)
            a = np.zeros(cap, dtype=old.dtype)
            a[:m] = old[:m]
            setattr(self, name, a)
        seg = np.empty((cap, 4))
        seg[:m] = self.segment[:m]
        self.segment = seg
        box = np.empty((4, cap))
        box[:, :m] = self.box[:, :m]
        self.box = box

    def add_node(self, x: np.ndarray, key: np.ndarray) -> int:
        """Append the state ``x (dim,)``, indexed at ``key`` (its embedded coordinates); returns
        its id. ``g`` and ``lmc`` start at ``inf``, with no parent and empty neighbour sets."""
        if self.n == self.states.shape[0]:
            self._grow_nodes()
        v = self.n
        self.states[v] = x
        self.n += 1
        self.children.append(set())
        self.out_edges.append([])
        self._out_arr.append(None)
        self._in_arr.append(None)
        self.in_edges.append([])
        self.node_index.add(key)
        return v

    def canonical_segments(
        self, tails: np.ndarray, heads: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Spatial segments ``(a, b)``, ``(k, 2)`` each, of node pairs in canonical order (older
        node -> newer node), so that an edge and its reverse get bit-identical collision and
        PDI results."""
        lo, hi = np.minimum(tails, heads), np.maximum(tails, heads)
        return self.states[lo, :2], self.states[hi, :2]

    def add_edges(
        self,
        tails: np.ndarray,
        heads: np.ndarray,
        lengths: np.ndarray,
        original: np.ndarray,
        static_hits: np.ndarray,
        human_hit: np.ndarray,
        pdi: np.ndarray,
        waiting: bool = False,
    ) -> np.ndarray:
        """Register the directed edges ``tails[i] -> heads[i]`` (``(k,)`` each) with their
        lengths, original flags, blocking counts and flags and PDIs (``(k,)`` each; the
        segments are :meth:`canonical_segments`); returns their ids ``(k,)``. Each joins
        ``N+`` of its tail and ``N-`` of its head; its cost is :meth:`cost_values`."""
        tails, heads = np.asarray(tails), np.asarray(heads)
        k = len(tails)
        if self.m + k > self.tail.shape[0]:
            self._grow_edges(self.m + k)
        es = np.arange(self.m, self.m + k)
        self.m += k
        self.tail[es] = tails
        self.head[es] = heads
        self.length[es] = lengths
        self.waiting[es] = waiting
        self.original[es] = original
        self.alive[es] = True
        self.topology += 1
        a, b = self.canonical_segments(tails, heads)
        self.segment[es, :2] = a
        self.segment[es, 2:] = b
        self.box[:2, es] = np.minimum(a, b).T
        self.box[2:, es] = np.maximum(a, b).T
        a, b = self.segments(es)
        self.spatial_length[es] = np.linalg.norm(b - a, axis=1)
        self.static_hits[es] = static_hits
        self.human_hit[es] = human_hit
        self.pdi[es] = pdi
        self.cost[es] = self.cost_values(es)
        if np.any(human_hit):
            self.human_edges = np.concatenate([self.human_edges, es[human_hit]])
        nz = pdi != 0.0
        if np.any(nz):
            self.pdi_edges = np.concatenate([self.pdi_edges, es[nz]])
        self.edge_index.add(0.5 * (a + b))
        self.max_spatial_length = max(self.max_spatial_length, float(self.spatial_length[es].max()))
        out_e, in_e, out_arr, in_arr = self.out_edges, self.in_edges, self._out_arr, self._in_arr
        for e, t, h in zip(es.tolist(), tails.tolist(), heads.tolist()):
            out_e[t].append(e)
            out_arr[t] = None
            in_e[h].append(e)
            in_arr[h] = None
        run = ~np.asarray(original, dtype=bool)
        if np.any(run):
            np.maximum.at(self.max_running, tails[run], np.asarray(lengths)[run])
        return es

    # -- edges ---------------------------------------------------------------------------------
    def cost_values(self, es: np.ndarray) -> np.ndarray:
        """Current cost ``d (1 + PDI)`` (method §7) of edges ``es``, ``inf`` where blocked."""
        blocked = (self.static_hits[es] > 0) | self.human_hit[es]
        return np.where(blocked, INF, self.length[es] * (1.0 + self.pdi[es]))

    def segments(self, es: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Canonical spatial segments ``(a, b)``, ``(k, 2)`` each, of edges ``es``: stored at
        insertion (nodes never move), as a tick reads tens of thousands."""
        seg = self.segment[es]
        return seg[:, :2], seg[:, 2:]

    def live_edges(self) -> np.ndarray:
        """Ids of the live edges, ascending."""
        return np.flatnonzero(self.alive[: self.m])

    def edges_near(self, center: np.ndarray, radius: float) -> np.ndarray:
        """Live edges whose spatial segment may pass within ``radius`` of ``center (2,)``."""
        ids = self.edge_index.query_ball(center, radius + 0.5 * self.max_spatial_length + 1e-9)
        return ids[self.alive[ids]]

    def edges_in_boxes(self, circles) -> np.ndarray:
        """``(k, m)`` bool: live edge ``e`` may pass within ``radius`` of ``centre`` for circle
        ``j`` of ``circles`` (``(centre, radius)`` pairs), i.e. their bounding boxes overlap (a
        necessary condition; callers test exactly). Contiguous scans of the edges' boxes: a
        tick's dozen large circles cover most edges, where tree queries return long Python
        lists."""
        m, k = self.m, len(circles)
        out = np.empty((k, m), dtype=bool)
        x_lo, y_lo, x_hi, y_hi = self.box[:, :m]
        alive = self.alive[:m]
        for j, (c, r) in enumerate(circles):
            o = out[j]
            np.less_equal(x_lo, c[0] + r, out=o)
            o &= x_hi >= c[0] - r
            o &= y_lo <= c[1] + r
            o &= y_hi >= c[1] - r
            o &= alive
        return out

    # -- neighbour sets ------------------------------------------------------------------------
    def n_plus(self, v: int) -> np.ndarray:
        """Live edge ids of ``N+(v)``."""
        es = self._out_arr[v]
        if es is None:
            es = np.asarray(self.out_edges[v], dtype=np.int64)
            self._out_arr[v] = es
        # Out-edges die only through culls of v itself, which rewrite the list.
        return es

    def n_minus(self, v: int) -> np.ndarray:
        """Live edge ids of ``N-(v)`` (dead ids, left by culls at the tail, are dropped here)."""
        es = self._in_arr[v]
        if es is None:
            es = np.asarray(self.in_edges[v], dtype=np.int64)
        live = self.alive[es]
        if not live.all():
            es = es[live]
            self.in_edges[v] = es.tolist()
        self._in_arr[v] = es
        return es

    def cull(self, v: int, keep: np.ndarray, drop: np.ndarray) -> None:
        """Drop the out-edges ``drop`` of ``v`` (they leave both ends' sets: ``N-`` of their
        heads drops them when next read); ``keep`` is the rest of ``N+(v)``."""
        self.alive[drop] = False
        self.topology += 1
        self.set_n_plus(v, keep)

    def set_n_plus(self, v: int, es: np.ndarray) -> None:
        """Replace ``N+(v)`` by the live edge ids ``es``, and its longest running edge."""
        self.out_edges[v] = es.tolist()
        self._out_arr[v] = es
        self.update_max_running(v, es)

    def update_max_running(self, v: int, es: np.ndarray) -> None:
        """``max_running[v]`` from ``N+(v) = es``."""
        rest = es[~self.original[es]]
        self.max_running[v] = float(self.length[rest].max()) if rest.size else 0.0

    # -- the tree ------------------------------------------------------------------------------
    def make_parent(self, v: int, u: int, e: int) -> None:
        """Make ``u`` the parent of ``v`` through edge ``e = (v -> u)``."""
        p = self.parent[v]
        if p >= 0:
            self.children[p].discard(v)
        self.parent[v] = u
        self.parent_edge[v] = e
        self.children[u].add(v)

    def detach(self, v: int) -> None:
        """Take ``v`` off its parent (it keeps its children)."""
        p = self.parent[v]
        if p >= 0:
            self.children[p].discard(v)
        self.parent[v] = -1
        self.parent_edge[v] = -1
