"""The Dijkstra rebuild of an RRTX tree and the bulk cull that follows it.

A batch of cost changes that touches much of the graph (walkers whose future regions cover it)
is cheaper to settle at once than to propagate node by node: one SciPy Dijkstra from the root
over the reversed live edges gives the state a full drain with epsilon = 0 reaches (every node
at its shortest-path cost, parents the predecessors), and :func:`cull_all` then runs Alg 3 for
every node, as such a drain would (each popped node's ``update_lmc`` culls first).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from planner.rrtx.storage import Graph, index_union

__all__ = ["ShortestPathTree", "cull_all"]


class ShortestPathTree:
    """Writes the shortest-path tree of a graph's current costs into the graph.

    The CSR structure of the Dijkstra graph depends on the live edge set only (replanning
    ticks change costs, not edges): it is built once per topology and kept here; each rebuild
    then only gathers the costs.
    """

    def __init__(self):
        self._key: tuple[int, int] | None = None  # (graph topology, node count) of the arrays
        self._arrays: tuple[np.ndarray, ...] = ()  # (live edge ids, tails, heads, indptr)

    def _structure(self, graph: Graph) -> tuple[np.ndarray, ...]:
        key = (graph.topology, graph.n)
        if self._key != key:
            # Blocked edges stay in the structure at weight inf, which Dijkstra never relaxes.
            n = graph.n
            live = graph.live_edges()
            h = graph.head[live]
            # by Dijkstra row (the head); 16-bit keys take NumPy's radix sort (the topology
            # changes every tick that adds a node, so this sort runs every tick)
            order_key = h.astype(np.uint16) if n <= 1 << 16 else h
            live = live[np.argsort(order_key, kind="stable")]
            indptr = np.zeros(n + 1, dtype=np.int32)
            np.cumsum(np.bincount(h, minlength=n), out=indptr[1:])
            t32 = graph.tail[live].astype(np.int32)
            self._key = key
            self._arrays = (live, t32, graph.head[live], indptr)
        return self._arrays

    def rebuild(self, graph: Graph, root: int) -> np.ndarray:
        """Set ``g = lmc =`` the shortest-path cost to ``root`` of every node and parents to the
        Dijkstra predecessors (``inf`` and no parent where none is finite); returns the live
        edges that are not parent edges ``(k,)``. Queue flags and orphans are the caller's.

        Edge ``v -> u`` (cost ``c``) is the arc ``u -> v`` of the Dijkstra graph; there is at
        most one live edge per ordered pair (``extend`` pairs a new node with each old node
        once), so the graph has no parallel arcs and the parent edge of ``v`` is found as its
        edge to ``pred(v)``. SciPy keeps explicit zeros of a CSR matrix as arcs (the
        zero-cost waiting edges at the goal); ``inf`` arcs are never relaxed.
        """
        n = graph.n
        live, t, h, indptr = self._structure(graph)
        csr = csr_matrix((graph.cost[live], t, indptr), shape=(n, n), copy=False)
        dist, pred = dijkstra(csr, directed=True, indices=root, return_predecessors=True)
        par = pred.astype(np.int64)
        par[par < 0] = -1
        pe = np.full(n, -1, dtype=np.int64)
        # The parent edge of v is its live edge v -> par[v] (one per ordered pair).
        is_pe = par[t] == h
        pe[t[is_pe]] = live[is_pe]
        old = graph.parent[:n]
        children = graph.children
        chg = np.flatnonzero(par != old)
        for v, o, q in zip(chg.tolist(), old[chg].tolist(), par[chg].tolist()):
            if o >= 0:
                children[o].discard(v)
            if q >= 0:
                children[q].add(v)
        graph.parent[:n] = par
        graph.parent_edge[:n] = pe
        graph.g[:n] = dist
        graph.lmc[:n] = dist
        return live[~is_pe]


def cull_all(graph: Graph, candidates: np.ndarray, r: float) -> None:
    """Alg 3 for every node at once: drop the running edges among ``candidates`` (live edges,
    none of them a parent edge) that are longer than the ball radius ``r``."""
    drop = candidates[~graph.original[candidates] & (graph.length[candidates] > r)]
    if drop.size == 0:
        return
    graph.kill_edges(drop)
    graph.prune_out_edges(index_union([graph.tail[drop]], graph.n))
