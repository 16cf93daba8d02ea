"""Graph storage of RRTX: growable node and edge arrays and the neighbour sets.

The graph is private to its planner (``RRTX._graph``, as OMPL keeps a planner's graph in
members ending in ``_``); tests, benchmarks and the viewer read it through ``RRTX.snapshot()``,
as OMPL's planners export ``PlannerData``. Arrays are allocated with spare capacity and doubled
when full; ids below ``n`` (nodes) and ``m`` (edges) have been used, and a used id is either
live or free. Storage is reused: a node that leaves the graph (retired into the robot's past)
frees its id and its edges' ids, a culled edge frees its id, and new nodes and edges take free
ids before new ones, so a graph of bounded size keeps bounded arrays however long it runs. A
freed edge id is reused only once no neighbour list holds it any more (:meth:`recycle`).

Per node ``v``: its state, ``g``, ``lmc``, parent and parent edge, queue membership, orphan flag
(in ``V_c``), children, and the neighbour sets as lists of edge ids: ``N+(v)`` = the live edges
with tail ``v``, ``N-(u)`` = the live edges with head ``u``, each kept in a block of one pool
(:class:`EdgeLists`), so a batch's tens of thousands of edges join them by array operations.
Per directed edge ``e = (v -> u)`` (child side ``v`` = tail, parent side ``u`` = head): its
length ``d(v, u)``, its PDI, whether a static obstacle or a pedestrian blocks it, its current
cost (``inf`` while blocked, the length kept for when the obstacle goes away), and whether it
is an *original* edge of ``v`` (``N0+(v)``, never culled) or a *running* one (``Nr+(v)``).
Every edge also stores its spatial segment in a canonical order and that segment's bounding
box.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from planner.arrays import put_rows, row_norms, take_rows
from planner.spatial import PointIndex, grow_mapped, mapped_zeros

__all__ = ["EdgeLists", "Graph", "index_union"]

INF = math.inf


def index_union(parts: Iterable[np.ndarray], size: int) -> np.ndarray:
    """Sorted union of index arrays below ``size`` (a mask: cheaper than ``np.unique``)."""
    mask = np.zeros(size, dtype=bool)
    for a in parts:
        mask[a] = True
    return np.flatnonzero(mask)


def _ragged(starts: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """The concatenated ranges ``starts[i] .. starts[i] + sizes[i] - 1`` (``(sizes.sum(),)``),
    without a Python loop: ``arange`` of the total, shifted per range by its start minus the
    number of slots before it."""
    sizes = np.asarray(sizes, dtype=np.int64)
    total = int(sizes.sum())
    before = np.cumsum(sizes) - sizes
    return np.arange(total, dtype=np.int64) + np.repeat(starts - before, sizes)


class EdgeLists:
    """Per-node lists of edge ids in one pool of blocks (a CSR layout with append capacity).

    Node ``v``'s list is ``pool[start[v] : start[v] + size[v]]``; its block has room for
    ``cap[v]`` ids. Appending a batch of ``(node, edge)`` pairs is array work: each node's new
    ids go after its current ones, and a node whose block is too small moves to a fresh block
    of twice its new size at the end of the pool (amortised ``O(1)`` copies per id, as for a
    growable array). The blocks a move abandons are garbage; when the pool is full and garbage is
    at least a third of it, the pool is compacted (blocks laid out by node id again) before it
    is doubled. A list
    keeps the order in which its ids were appended (removals keep the order of the rest), so
    ties broken by list order are broken as with Python lists.

    Attributes:
      pool: ``(pool_cap,)`` int64, the blocks (slots outside ``start[v] + [0, size[v])`` hold
        nothing).
      start, size, cap: ``(node_cap,)`` int64, each node's block.
      top: slots ``[0, top)`` of the pool are taken by blocks (live or abandoned).
      garbage: the slots of abandoned blocks below ``top``.
    """

    MIN_BLOCK = 8  # the smallest block a node gets on its first append

    def __init__(self, node_capacity: int = 1024, pool_capacity: int = 4096):
        self.pool = mapped_zeros(pool_capacity, np.int64)
        self.start = np.zeros(node_capacity, dtype=np.int64)
        self.size = np.zeros(node_capacity, dtype=np.int64)
        self.cap = np.zeros(node_capacity, dtype=np.int64)
        self.top = 0
        self.garbage = 0

    def reserve_nodes(self, node_capacity: int) -> None:
        """Room for node ids below ``node_capacity`` (new ones with empty lists, no block)."""
        old = self.start.shape[0]
        if node_capacity <= old:
            return
        for name in ("start", "size", "cap"):
            a = np.zeros(node_capacity, dtype=np.int64)
            a[:old] = getattr(self, name)
            setattr(self, name, a)

    # -- reading ---------------------------------------------------------------------------
    def get(self, v: int) -> np.ndarray:
        """The list of ``v`` ``(size[v],)``: a read-only view into the pool, valid until the
        lists next change (callers that keep it across a change copy it)."""
        s = self.start[v]
        out = self.pool[s : s + self.size[v]]
        out.flags.writeable = False
        return out

    def __getitem__(self, v: int) -> list[int]:
        """The list of ``v`` as a Python list (the accessor of the former list-of-lists
        storage, kept for code that reads ``graph.out_edges[v]``)."""
        s = int(self.start[v])
        return self.pool[s : s + int(self.size[v])].tolist()

    def __len__(self) -> int:
        return self.start.shape[0]

    def gather(self, vs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The lists of nodes ``vs (k,)`` concatenated ``(sum of sizes,)``, and their sizes
        ``(k,)``."""
        vs = np.asarray(vs, dtype=np.int64)
        sizes = self.size[vs]
        return self.pool[_ragged(self.start[vs], sizes)], sizes

    # -- writing ---------------------------------------------------------------------------
    def _take(self, n: int) -> int:
        """``n`` fresh slots at the top of the pool (compacting or doubling it first when it
        is full); returns the first."""
        if self.top + n > self.pool.shape[0]:
            # Blocks that double leave garbage of up to about their live size: compacting at
            # a third frees room without doubling the pool, and the copy of the live two
            # thirds is paid for by the moves that abandoned the third.
            if 3 * self.garbage >= self.top:
                self._compact()
            if self.top + n > self.pool.shape[0]:
                cap = self.pool.shape[0]
                while cap < self.top + n:
                    cap *= 4  # (as the edge arrays)
                grow_mapped(vars(self), "pool", cap, self.top)
        s = self.top
        self.top += n
        return s

    def _compact(self) -> None:
        """Lay the blocks out again by node id, dropping the abandoned ones."""
        vs = np.flatnonzero(self.cap)
        caps = self.cap[vs]
        new_start = np.cumsum(caps) - caps
        ids, sizes = self.gather(vs)
        self.pool[_ragged(new_start, sizes)] = ids  # (gathered first: blocks only move down)
        self.start[vs] = new_start
        self.top = int(caps.sum())
        self.garbage = 0

    def _move(self, vs: np.ndarray, need: np.ndarray) -> None:
        """Give the nodes ``vs (k,)`` (distinct) blocks of ``max(MIN_BLOCK, 2 need)`` slots at
        the top of the pool, with their current lists copied over."""
        caps = np.maximum(self.MIN_BLOCK, 2 * need)
        ids, sizes = self.gather(vs)  # before _take: it may compact the pool
        self.garbage += int(self.cap[vs].sum())
        self.cap[vs] = 0  # (a compaction inside _take skips the blocks being moved)
        s0 = self._take(int(caps.sum()))
        new_start = s0 + np.cumsum(caps) - caps
        self.pool[_ragged(new_start, sizes)] = ids
        self.start[vs] = new_start
        self.cap[vs] = caps

    def append(self, nodes: np.ndarray, es: np.ndarray) -> None:
        """Append each edge id ``es[i]`` to the list of ``nodes[i]`` (``(k,)`` each), in the
        order of ``es`` within each node."""
        nodes = np.asarray(nodes, dtype=np.int64)
        es = np.asarray(es, dtype=np.int64)
        if nodes.size == 0:
            return
        # 16-bit keys take NumPy's radix sort (stable: each node's ids keep their order)
        key = nodes.astype(np.uint16) if self.start.shape[0] <= 1 << 16 else nodes
        order = np.argsort(key, kind="stable")
        ns = nodes[order]
        first = np.r_[True, ns[1:] != ns[:-1]]
        heads = np.flatnonzero(first)  # where each node's run starts in ns
        us = ns[heads]
        counts = np.diff(np.r_[heads, ns.size])
        need = self.size[us] + counts
        full = need > self.cap[us]
        if np.any(full):
            self._move(us[full], need[full])
        # slot of ns[j]: after the node's current ids, at its rank within its run
        rank = np.arange(ns.size) - np.repeat(heads, counts)
        self.pool[self.start[ns] + self.size[ns] + rank] = es[order]
        self.size[us] = need

    def set(self, v: int, es: np.ndarray) -> None:
        """Replace the list of ``v`` by ``es``."""
        k = len(es)
        if k > self.cap[v]:
            self.size[v] = 0
            self._move(np.array([v]), np.array([k]))
        s = self.start[v]
        self.pool[s : s + k] = es
        self.size[v] = k

    def clear(self, vs: np.ndarray) -> None:
        """Empty the lists of nodes ``vs`` (their blocks stay theirs, for reused ids)."""
        self.size[vs] = 0

    def keep(self, vs: np.ndarray, alive: np.ndarray) -> None:
        """Drop from the lists of the nodes ``vs (k,)`` (distinct) every id ``e`` with
        ``alive[e]`` false, keeping the order of the rest: one gather, one mask, one scatter
        into the blocks' fronts."""
        vs = np.asarray(vs, dtype=np.int64)
        ids, sizes = self.gather(vs)
        live = alive[ids]
        owner = np.repeat(np.arange(vs.size), sizes)
        kept = np.bincount(owner[live], minlength=vs.size)
        self.pool[_ragged(self.start[vs], kept)] = ids[live]  # (read before written)
        self.size[vs] = kept


class Graph:
    """The nodes, edges and neighbour sets of an RRTX graph in ``dim``-dimensional states.

    Node fields (arrays of the node capacity; rows ``:n`` used, ``node_alive`` of them live):
      states: ``(cap, dim)`` states (``(x, y)`` or ``(x, y, t)``; NaN in free rows).
      node_alive: ``(cap,)`` bool, the id holds a node.
      g, lmc: ``(cap,)`` cost-to-goal and look-ahead cost (``inf`` when unknown).
      parent, parent_edge: ``(cap,)`` int64, the parent node and the edge to it (-1: none).
      in_queue, queue_version: ``(cap,)`` whether the node is in Q, and the version of its
        latest heap entry (older entries are stale: the heap deletes lazily).
      orphan: ``(cap,)`` bool, the node is in the orphan set ``V_c``.
      max_running: ``(cap,)`` the longest live running out-edge (0 if none): a cull at a ball
        radius at least this long has nothing to drop.
      children: per node, the set of its children.
      out_edges: :class:`EdgeLists`, per node ``v`` the edge ids of ``N+(v)`` (exact: out-edges
        die only by culls of ``v`` itself, which rewrite the list); ``out_edges[v]`` is a
        Python list, :meth:`n_plus` the array.
      in_edges: :class:`EdgeLists`, per node ``u`` the edge ids of ``N-(u)``, possibly with
        dead ids that culls at the tails left behind (dropped by :meth:`n_minus`).
      node_index: the nodes' embedded states (ball and nearest-neighbour queries); a node
        added without a key (space-time's root at the end of time) is not indexed.
      n_live: the number of live nodes.

    Edge fields (arrays of the edge capacity; rows ``:m`` used, ``alive`` of them live):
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
      segment: ``(cap, 4)`` the canonical spatial segment ``(a, b)``
        (:meth:`canonical_segments`).
      times: ``(cap, 2)`` in space-time the times of its ends (:meth:`orient_times`), else
        ``None``.
      box: its bounding box, four ``(cap,)`` arrays ``x_lo, y_lo, x_hi, y_hi`` (contiguous:
        every tick scans them; separate, so that each grows in place).
      edge_index: the live segments' midpoints (range queries around obstacles).
      max_spatial_length: the longest spatial segment so far (pads midpoint range queries).
      topology: bumped whenever the live edge set changes (a cache key).
      pdi_edges: ids of edges with a nonzero PDI (those the next re-costing must reset).
      human_edges: ids of edges blocked by pedestrians (those the next blocking must reset).
    """

    def __init__(self, dim: int, node_capacity: int = 1024, edge_capacity: int = 4096):
        self.dim = dim
        self.n = 0
        self.n_live = 0
        cap = node_capacity
        self.states = np.full((cap, dim), np.nan)
        self.node_alive = np.zeros(cap, dtype=bool)
        self.g = np.full(cap, INF)
        self.lmc = np.full(cap, INF)
        self.parent = np.full(cap, -1, dtype=np.int64)
        self.parent_edge = np.full(cap, -1, dtype=np.int64)
        self.in_queue = np.zeros(cap, dtype=bool)
        self.queue_version = np.zeros(cap, dtype=np.int64)
        self.orphan = np.zeros(cap, dtype=bool)
        self.max_running = np.zeros(cap)
        self.children: list[set[int]] = []
        self.out_edges = EdgeLists(cap, edge_capacity)
        self.in_edges = EdgeLists(cap, edge_capacity)
        self.node_index = PointIndex(dim)
        self._free_nodes: list[int] = []  # ids of retired nodes, reused first

        self.m = 0
        ecap = edge_capacity
        self.tail = mapped_zeros(ecap, np.int64)
        self.head = mapped_zeros(ecap, np.int64)
        self.length = mapped_zeros(ecap)
        self.spatial_length = mapped_zeros(ecap)
        self.waiting = mapped_zeros(ecap, bool)
        self.pdi = mapped_zeros(ecap)
        self.static_hits = mapped_zeros(ecap, np.int32)
        self.human_hit = mapped_zeros(ecap, bool)
        self.cost = mapped_zeros(ecap)
        self.original = mapped_zeros(ecap, bool)
        self.alive = mapped_zeros(ecap, bool)
        self.segment = mapped_zeros((ecap, 4))
        # space-time: the segment's end times (earlier first), stored as its ends are, since a
        # tick gathers tens of thousands (from the nodes' states: 0.9 ms on a Hotel tick)
        self.times = mapped_zeros((ecap, 2)) if dim == 3 else None
        self.box = [mapped_zeros(ecap) for _ in range(4)]
        self.edge_index = PointIndex(2)
        self.max_spatial_length = 0.0
        self.topology = 0
        self.pdi_edges = np.zeros(0, dtype=np.int64)
        self.human_edges = np.zeros(0, dtype=np.int64)
        self._free_edges: list[int] = []  # dead edge ids no neighbour list holds: reusable
        self._dead_edges: list[np.ndarray] = []  # dead ids still in a head's in_edges list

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
            ("node_alive", False, bool),
        ):
            a = np.full(cap, fill, dtype=dtype)
            a[:n] = getattr(self, name)[:n]
            setattr(self, name, a)
        x = np.full((cap, self.dim), np.nan)
        x[:n] = self.states[:n]
        self.states = x
        self.out_edges.reserve_nodes(cap)
        self.in_edges.reserve_nodes(cap)

    def _grow_edges(self, need: int) -> None:
        cap = self.tail.shape[0]
        # every edge field (~120 bytes an edge) grows in place (grow_mapped: its pages are
        # neither copied nor touched again); x4: fewer growths, and capacity that is never
        # written stays unbacked by pages
        while cap < need:
            cap *= 4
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
            "segment",
            "times",
        ):
            if getattr(self, name) is not None:  # (times is None in the plane)
                grow_mapped(vars(self), name, cap, m)
        for i in range(4):
            grow_mapped(self.box, i, cap, m)

    def add_node(self, x: np.ndarray, key: np.ndarray | None) -> int:
        """Add the state ``x (dim,)``, indexed at ``key`` (its embedded coordinates; ``None``:
        not indexed); returns its id (a free one first). ``g`` and ``lmc`` start at ``inf``,
        with no parent and empty neighbour sets."""
        if self._free_nodes:
            v = self._free_nodes.pop()
        else:
            if self.n == self.states.shape[0]:
                self._grow_nodes()
            v = self.n
            self.n += 1
            self.children.append(set())
        self.states[v] = x
        self.node_alive[v] = True
        self.n_live += 1
        if key is not None:
            self.node_index.insert(np.array([v]), np.asarray(key, dtype=float)[None])
        return v

    def add_nodes(self, X: np.ndarray, keys: np.ndarray) -> np.ndarray:
        """Add the states ``X (k, dim)``, indexed at ``keys (k, dim)``, in one go: their ids
        ``(k,)`` (free ones first, as :meth:`add_node` would hand them out one by one), with
        ``g = lmc = inf``, no parent and empty neighbour sets."""
        X = np.asarray(X, dtype=float).reshape(-1, self.dim)
        k = X.shape[0]
        free = self._free_nodes
        reuse = min(k, len(free))
        ids = [free.pop() for _ in range(reuse)]
        fresh = k - reuse
        while self.n + fresh > self.states.shape[0]:
            self._grow_nodes()
        ids.extend(range(self.n, self.n + fresh))
        self.children.extend(set() for _ in range(fresh))
        self.n += fresh
        vs = np.asarray(ids, dtype=np.int64)
        put_rows(self.states, vs, X)
        self.node_alive[vs] = True
        self.n_live += k
        self.node_index.insert(vs, np.asarray(keys, dtype=float).reshape(k, -1))
        return vs

    def remove_nodes(self, vs: np.ndarray, detach_children: bool = False) -> np.ndarray:
        """Take the nodes ``vs`` out of the graph and free their ids, with every edge that
        touches them; returns those edges ``(k,)``. The tails outside ``vs`` of their in-edges
        lose those edges from ``N+``. A node outside ``vs`` whose parent is in ``vs`` is
        detached when ``detach_children`` (the caller repairs the tree, e.g. by a rebuild);
        else there must be none (in space-time, ``vs`` holding every node before some time:
        edges lead forward in time). Queue flags are the caller's. The ids of the removed edges
        are freed by the next :meth:`recycle`, once no neighbour list holds them."""
        vs = np.asarray(vs, dtype=np.int64)
        if vs.size == 0:
            return np.zeros(0, dtype=np.int64)
        leaving = np.zeros(self.n, dtype=bool)
        leaving[vs] = True
        outs = [self.n_plus(v) for v in vs.tolist()]
        ins = [self.n_minus(v) for v in vs.tolist()]
        es = index_union(outs + ins, self.m)
        es = es[self.alive[es]]
        # tails that stay lose their edges into vs from N+
        tails = self.tail[es]
        stay = index_union([tails[~leaving[tails]]], self.n)
        self.alive[es] = False
        self.prune_out_edges(stay)
        self.edge_index.remove(es)
        self._dead_edges.append(es)
        self.topology += 1
        children = self.children
        for v, p in zip(vs.tolist(), self.parent[vs].tolist()):
            if p >= 0 and not leaving[p]:
                children[p].discard(v)
            orphans = [c for c in children[v] if not leaving[c]]
            if orphans:
                if not detach_children:
                    raise ValueError(f"remove_nodes: node {v} has children {orphans[:5]} that stay")
                for c in orphans:
                    self.parent[c] = -1
                    self.parent_edge[c] = -1
            children[v] = set()
        self.out_edges.clear(vs)
        self.in_edges.clear(vs)
        self.node_index.remove(vs)
        self.states[vs] = np.nan
        self.g[vs] = INF
        self.lmc[vs] = INF
        self.parent[vs] = -1
        self.parent_edge[vs] = -1
        self.orphan[vs] = False
        self.max_running[vs] = 0.0
        self.node_alive[vs] = False
        self.n_live -= int(vs.size)
        self._free_nodes.extend(vs.tolist())
        return es

    def n_dead(self) -> int:
        """How many dead edge ids wait for :meth:`recycle` (an id may count twice)."""
        return sum(a.size for a in self._dead_edges)

    def recycle(self) -> int:
        """Make the ids of dead edges (culled, or removed with their tails) reusable: each is
        dropped from the ``in_edges`` list of its head first (those lists drop dead ids only
        lazily), so a reused id can never surface in a list it no longer belongs to. The
        pedestrian and danger bookkeeping forgets them too. Returns the number freed."""
        if not self._dead_edges:
            return 0
        dead = index_union(self._dead_edges, self.m)
        self._dead_edges = []
        dead = dead[~self.alive[dead]]  # (an id is dead once)
        heads = index_union([self.head[dead]], self.n)
        self.in_edges.keep(heads[self.node_alive[heads]], self.alive)
        gone = np.zeros(self.m, dtype=bool)
        gone[dead] = True
        self.pdi_edges = self.pdi_edges[~gone[self.pdi_edges]]
        self.human_edges = self.human_edges[~gone[self.human_edges]]
        self.pdi[dead] = 0.0
        self.human_hit[dead] = False
        self.static_hits[dead] = 0
        self.waiting[dead] = False
        self._free_edges.extend(dead.tolist())
        return int(dead.size)

    def canonical_segments(
        self, tails: np.ndarray, heads: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Spatial segments ``(a, b)``, ``(k, 2)`` each, of node pairs in canonical order
        (:meth:`orient`)."""
        return self.orient(take_rows(self.states, tails), take_rows(self.states, heads))

    def orient(self, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The spatial segments between states ``p`` and ``q`` (``(k, dim)`` each, or one of
        them ``(dim,)``) in canonical order, so that an edge and its reverse, and an edge and
        its recomputation, get bit-identical collision and PDI results: in space-time from the
        earlier state to the later one (an edge leads forward in time), in the plane from the
        lexicographically smaller ``(x, y)``. Ids play no part (they are reused)."""
        p, q = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(q, dtype=float))
        if self.dim == 3:
            first = p[:, 2] <= q[:, 2]
        else:
            first = (p[:, 0] < q[:, 0]) | ((p[:, 0] == q[:, 0]) & (p[:, 1] <= q[:, 1]))
        f = first[:, None]
        return np.where(f, p[:, :2], q[:, :2]), np.where(f, q[:, :2], p[:, :2])

    def orient_times(self, p: np.ndarray, q: np.ndarray):
        """The times ``(t_a, t_b)`` (``(k,)`` each) of the ends of :meth:`orient`'s segments in
        the same order (earlier first), or ``None`` in the plane: what a time-dependent cost
        (``uses_time``) gets beside the spatial segments."""
        if self.dim != 3:
            return None
        p, q = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(q, dtype=float))
        return np.minimum(p[:, 2], q[:, 2]), np.maximum(p[:, 2], q[:, 2])

    def segment_times(self, es: np.ndarray):
        """:meth:`orient_times` of edges ``es`` (``None`` in the plane): stored at insertion
        (nodes never move)."""
        if self.times is None:
            return None
        t = take_rows(self.times, es)
        return t[:, 0], t[:, 1]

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
        segments: tuple[np.ndarray, np.ndarray] | None = None,
        times: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Register the directed edges ``tails[i] -> heads[i]`` (``(k,)`` each) with their
        lengths, original flags, blocking counts and flags and PDIs (``(k,)`` each; the
        segments are :meth:`canonical_segments`, or ``segments``, ``(k, 2)`` each, when the
        caller has them already; in space-time their ends' times likewise :meth:`orient_times`
        or ``times``, ``(k,)`` each); returns their ids ``(k,)``, free ids first. Each joins
        ``N+`` of its tail and ``N-`` of its head; its cost is :meth:`cost_values`."""
        tails, heads = np.asarray(tails), np.asarray(heads)
        k = len(tails)
        free = self._free_edges
        reuse = min(k, len(free))
        fresh = k - reuse
        if self.m + fresh > self.tail.shape[0]:
            self._grow_edges(self.m + fresh)
        es = np.arange(self.m, self.m + fresh)
        if reuse:
            es = np.concatenate([np.asarray(free[len(free) - reuse :], dtype=np.int64), es])
            del free[len(free) - reuse :]
        m0 = self.m
        self.m += fresh
        self.topology += 1
        ends = None  # the end states, gathered once for the segments and the times
        if segments is None or (self.times is not None and times is None):
            ends = take_rows(self.states, tails), take_rows(self.states, heads)
        a, b = self.orient(*ends) if segments is None else segments
        if self.times is not None:
            t_a, t_b = self.orient_times(*ends) if times is None else times
        lengths = np.asarray(lengths, dtype=float)
        original = np.asarray(original, dtype=bool)
        human_hit = np.asarray(human_hit, dtype=bool)
        pdi = np.asarray(pdi, dtype=float)
        static_hits = np.asarray(static_hits)
        # the cost_values formula, from the inputs (no gather back from the arrays)
        blocked = (static_hits > 0) | human_hit
        cost = np.where(blocked, INF, lengths * (1.0 + pdi))
        spatial = row_norms(b - a)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        # Reused ids are scattered; the fresh ones, the last ``fresh`` of ``es``, are the
        # range m0 .. m0 + fresh: written as slices (a batch's ~56k edges, ~20 fields each)
        parts = [(slice(reuse, k), slice(m0, m0 + fresh))]
        if reuse:
            parts.append((slice(0, reuse), es[:reuse]))
        for src, dst in parts:
            self.tail[dst] = tails[src]
            self.head[dst] = heads[src]
            self.length[dst] = lengths[src]
            self.waiting[dst] = waiting
            self.original[dst] = original[src]
            self.alive[dst] = True
            if isinstance(dst, slice):
                self.segment[dst, :2] = a[src]
                self.segment[dst, 2:] = b[src]
                if self.times is not None:
                    self.times[dst, 0] = t_a[src]
                    self.times[dst, 1] = t_b[src]
            else:  # scattered (reused) ids: whole rows by put_rows (planner.arrays)
                put_rows(self.segment, dst, np.concatenate([a[src], b[src]], axis=1))
                if self.times is not None:
                    put_rows(self.times, dst, np.stack([t_a[src], t_b[src]], axis=1))
            for i in range(2):
                self.box[i][dst] = lo[src, i]
                self.box[2 + i][dst] = hi[src, i]
            self.spatial_length[dst] = spatial[src]
            self.static_hits[dst] = static_hits[src]
            self.human_hit[dst] = human_hit[src]
            self.pdi[dst] = pdi[src]
            self.cost[dst] = cost[src]
        if np.any(human_hit):
            self.human_edges = np.concatenate([self.human_edges, es[human_hit]])
        nz = pdi != 0.0
        if np.any(nz):
            self.pdi_edges = np.concatenate([self.pdi_edges, es[nz]])
        self.edge_index.insert(es, 0.5 * (a + b))
        self.max_spatial_length = max(self.max_spatial_length, float(spatial.max()))
        # array work whatever the batch (a batch adds tens of thousands of edges among a few
        # thousand nodes), in the order of ``es`` within each node
        self.out_edges.append(tails, es)
        self.in_edges.append(heads, es)
        run = ~original
        if np.any(run):
            np.maximum.at(self.max_running, tails[run], lengths[run])
        return es

    # -- edges ---------------------------------------------------------------------------------
    def cost_values(self, es: np.ndarray) -> np.ndarray:
        """Current cost ``d (1 + PDI)`` (method §7) of edges ``es``, ``inf`` where blocked."""
        blocked = (self.static_hits[es] > 0) | self.human_hit[es]
        return np.where(blocked, INF, self.length[es] * (1.0 + self.pdi[es]))

    def segments(self, es: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Canonical spatial segments ``(a, b)``, ``(k, 2)`` each, of edges ``es``: stored at
        insertion (nodes never move), as a tick reads tens of thousands."""
        seg = take_rows(self.segment, es)
        return seg[:, :2], seg[:, 2:]

    def n_live_edges(self) -> int:
        """The number of live edges."""
        return int(np.count_nonzero(self.alive[: self.m]))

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
        x_lo, y_lo, x_hi, y_hi = (b[:m] for b in self.box)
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
        """Live edge ids of ``N+(v)`` (a read-only view, valid until the lists change)."""
        # Out-edges die only through culls of v itself, which rewrite the list.
        return self.out_edges.get(v)

    def n_minus(self, v: int) -> np.ndarray:
        """Live edge ids of ``N-(v)`` (dead ids, left by culls at the tail, are dropped here;
        read-only, valid until the lists change)."""
        es = self.in_edges.get(v)
        live = self.alive[es]
        if not live.all():
            es = es[live]
            self.in_edges.set(v, es)
        return es

    def cull(self, v: int, keep: np.ndarray, drop: np.ndarray) -> None:
        """Drop the out-edges ``drop`` of ``v`` (they leave both ends' sets: ``N-`` of their
        heads drops them when next read); ``keep`` is the rest of ``N+(v)``."""
        self.kill_edges(drop)
        self.set_n_plus(v, keep)

    def kill_edges(self, es: np.ndarray) -> None:
        """Mark the edges ``es`` dead (culled): out of the edge index, their ids reusable
        after the next :meth:`recycle`. The caller rewrites ``N+`` of their tails."""
        self.alive[es] = False
        self.edge_index.remove(es)
        self._dead_edges.append(np.asarray(es, dtype=np.int64))
        self.topology += 1

    def set_n_plus(self, v: int, es: np.ndarray) -> None:
        """Replace ``N+(v)`` by the live edge ids ``es``, and its longest running edge."""
        self.out_edges.set(v, es)
        self.update_max_running(v, es)

    def prune_out_edges(self, vs: np.ndarray) -> None:
        """Rewrite ``N+(v)`` without its dead edges for each of the nodes ``vs`` (after a bulk
        cull), with their longest running edges recomputed in one pass over the edges."""
        vs = np.asarray(vs, dtype=np.int64)
        if vs.size == 0:
            return
        alive = self.alive
        self.out_edges.keep(vs, alive)
        m = self.m
        mine = np.zeros(self.states.shape[0], dtype=bool)
        mine[vs] = True
        run = np.flatnonzero(mine[self.tail[:m]] & alive[:m] & ~self.original[:m])
        self.max_running[vs] = 0.0
        np.maximum.at(self.max_running, self.tail[run], self.length[run])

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

    def adopt(self, vs: np.ndarray, us: np.ndarray, es: np.ndarray) -> None:
        """:meth:`make_parent` for nodes without a parent (a batch's new nodes): ``us[i]``
        becomes the parent of ``vs[i]`` through ``es[i] = (vs[i] -> us[i])`` (``(k,)`` each,
        ``vs`` distinct); the arrays in one go, only the children sets one by one."""
        assert np.all(self.parent[vs] < 0), "adopt: a node already has a parent"
        self.parent[vs] = us
        self.parent_edge[vs] = es
        children = self.children
        for v, u in zip(vs.tolist(), us.tolist()):
            children[u].add(v)

    def detach(self, v: int) -> None:
        """Take ``v`` off its parent (it keeps its children)."""
        p = self.parent[v]
        if p >= 0:
            self.children[p].discard(v)
        self.parent[v] = -1
        self.parent_edge[v] = -1
