"""The invariants of RRTX (docs/rrtx.md, "Checks"), recomputed from scratch.

:func:`check_invariants` is the tests' white-box check of a planner: it reads the planner's
private graph and queue (it belongs to the package) and recomputes what it can from the
geometry, the obstacles and the cost object.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from planner.costs import with_times
from planner.obstacles import segments_in_collision
from planner.rrtx.algorithm import RRTX

__all__ = ["check_invariants", "dijkstra_oracle", "check_optimal"]

INF = math.inf


def _blocked(P: RRTX, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The moves from states ``A`` to ``B`` (``(k, D)``) that touch an obstacle or a pedestrian
    now: the pedestrians' rectangles for all times (method §8), or walking on at their
    velocities in the planner's ``predict_humans`` mode."""
    a, b = P._graph.orient(A, B)  # the planner's canonical order (bit-identical results)
    if P.predict_humans is None:
        return segments_in_collision(a, b, P._obstacles + P._humans, P.robot_radius)
    static = segments_in_collision(a, b, P._obstacles, P.robot_radius)
    return static | P._predicted_hits(A, B)


def check_invariants(planner: RRTX, *, drained: bool = False, rtol: float = 1e-9) -> None:
    """Raise ``AssertionError`` naming the first broken invariant.

    Checks, from the arrays and from scratch: parent/children agree, parent chains reach the
    root or a disconnected node, time decreases along parents in space-time (1); parent edges
    are finite, feasible and collision-free (2, 11); ``g >= lmc`` (3); ``lmc(v) >= d(v, p) +
    lmc(p)``, with equality when ``drained`` (4); outside Q ``g - lmc <= eps`` (5); V_c empty and
    parentless non-roots at ``lmc = inf`` (6); stored costs equal costs recomputed from the
    obstacles, pedestrians and cost object (8); each live edge is in both ends' sets, ``N0+``
    edges are never culled (9); queue flags and keys match the heap (10); the robot's path is
    free (11); reused storage is clean: free node ids hold no state, no parent, no children,
    no neighbour list and no index entry, every live edge joins two live nodes, the spatial
    indices hold exactly the live nodes and edges, in space-time no node lies beyond the
    window's goal copies and the robot's target lies ahead of it (13). ``drained`` (with
    epsilon = 0) also checks ``g == lmc`` everywhere.
    """
    P = planner
    G = P._graph
    n, m = G.n, G.m
    sp = P.space
    root = P._root
    X = G.states[:n]
    par = G.parent[:n]
    g, lmc = G.g[:n], G.lmc[:n]
    alive_n = G.node_alive[:n]
    nodes = np.flatnonzero(alive_n)

    # 13. reused storage: free ids hold nothing, live edges join live nodes
    free = np.flatnonzero(~alive_n)
    assert G.n_live == nodes.size, "the live node count is off"
    assert alive_n[root], "the root is not a live node"
    if free.size:
        assert np.all(np.isnan(X[free])), "a free node id holds a state"
        assert np.all(par[free] == -1) and np.all(np.isinf(lmc[free])), "a free id has a tree"
        assert not G.in_queue[free].any() and not G.orphan[free].any(), "a free id is queued"
        for v in free.tolist():
            assert not G.children[v] and not G.out_edges[v] and not G.in_edges[v], (
                f"free node id {v} keeps children or neighbour lists"
            )
    live_e = np.flatnonzero(G.alive[:m])
    assert np.all(alive_n[G.tail[live_e]]) and np.all(alive_n[G.head[live_e]]), (
        "a live edge touches a free node id"
    )
    indexed = set(np.flatnonzero(G.node_index.present).tolist())
    want_indexed = set(nodes.tolist()) - ({root} if sp.is_spacetime else set())
    assert indexed == want_indexed, "the node index does not hold exactly the live nodes"
    assert set(np.flatnonzero(G.edge_index.present).tolist()) == set(live_e.tolist()), (
        "the edge index does not hold exactly the live edges"
    )
    for e in G._free_edges:
        assert not G.alive[e], f"free edge id {e} is live"
    if G._free_edges:
        fe = np.zeros(m, dtype=bool)
        fe[G._free_edges] = True
        for v in nodes.tolist():
            assert not np.any(fe[np.asarray(G.in_edges[v], dtype=np.int64)]), (
                f"a free edge id is still in N-({v})"
            )
    if sp.is_spacetime:
        copies = np.asarray(P._goal_nodes[1:], dtype=np.int64)
        assert np.all(alive_n[copies]), "a goal copy is not live"
        if copies.size:
            end = X[copies, 2].max()
            others = nodes[nodes != root]
            assert np.all(X[others, 2] <= end + 1e-9), "a node lies beyond the window"
        b = P.v_bot
        if b >= 0:
            assert alive_n[b], "the robot's target is a free id"
            assert b == root or X[b, 2] >= P.robot_state[2], "the robot's target is behind it"

    # 1. tree structure
    assert par[root] == -1, "the root has a parent"
    for v in nodes.tolist():
        for c in G.children[v]:
            assert par[c] == v, f"child {c} of {v} has parent {par[c]}"
        p = par[v]
        if p >= 0:
            assert v in G.children[p], f"{v} is missing from children of its parent {p}"
            e = G.parent_edge[v]
            assert G.tail[e] == v and G.head[e] == p, f"parent edge of {v} is not {v}->{p}"
            assert G.alive[e], f"parent edge of {v} is not live"
            if sp.is_spacetime:
                assert X[p, 2] > X[v, 2], f"time does not increase from {v} to its parent {p}"
    depth_ok = np.zeros(n, dtype=bool)
    depth_ok[root] = True
    for v in nodes.tolist():
        u, steps, path = v, 0, []
        while not depth_ok[u] and par[u] >= 0 and steps <= n:
            path.append(u)
            u = par[u]
            steps += 1
        assert steps <= n, f"parent chain from {v} has a cycle"
        assert u == root or depth_ok[u] or lmc[u] == INF, (
            f"parent chain from {v} ends at {u} with lmc {lmc[u]}, not the root"
        )
        depth_ok[path] = True

    # 2 and 11. parent edges finite, feasible, collision-free now
    kids = np.flatnonzero(par >= 0)
    if kids.size:
        pe = G.parent_edge[kids]
        assert np.all(np.isfinite(G.cost[pe])), "a parent edge has infinite cost"
        w = G.waiting[pe]
        assert np.all(sp.valid_move(X[kids[~w]], X[par[kids[~w]]])), "infeasible parent edge"
        hit = _blocked(P, X[kids], X[par[kids]])
        assert not np.any(hit), f"tree edges of {kids[hit][:5]} touch an obstacle"

    # 3, 5. g >= lmc; consistency outside Q (free ids: inf >= inf)
    assert np.all(g >= lmc), f"g < lmc at {np.flatnonzero(~(g >= lmc))[:5]}"
    outq = ~G.in_queue[:n]
    fin = np.isfinite(g)
    bad = outq & fin & (g - np.where(fin, lmc, 0) > P.epsilon + 1e-12)
    assert not np.any(bad), f"g - lmc > eps outside Q at {np.flatnonzero(bad)[:5]}"
    assert not np.any(outq & ~fin & np.isfinite(lmc)), "g = inf with finite lmc outside Q"

    # 4. lmc vs parent edge
    if kids.size:
        lhs = lmc[kids]
        rhs = G.cost[G.parent_edge[kids]] + lmc[par[kids]]
        assert np.all(lhs >= rhs - rtol * (1 + rhs)), "lmc(v) < d(v, p) + lmc(p)"
        if drained:
            assert np.allclose(lhs, rhs, rtol=rtol, atol=rtol), "lmc(v) != d(v, p) + lmc(p)"
    if drained:
        assert not G.in_queue[:n].any(), "Q is not empty after a drain"
        both = np.isfinite(g) | np.isfinite(lmc)
        assert np.all(g[both] == lmc[both]), "g != lmc after a drain"

    # 6. orphans
    assert not P._Vc and not G.orphan[:n].any(), "V_c is not empty"
    lone = (par < 0) & (np.arange(n) != root) & alive_n
    assert np.all(lmc[lone] == INF), f"parentless nodes with finite lmc: {np.flatnonzero(lone)[:5]}"

    # 8. stored costs from scratch
    live = np.flatnonzero(G.alive[:m])
    t, h = G.tail[live], G.head[live]
    w = G.waiting[live]
    d = np.where(w, 0.0, sp.distance(X[t], X[h]))
    assert np.allclose(G.length[live], d, rtol=1e-12, atol=1e-12), "stored lengths differ"
    assert np.all(w | sp.valid_move(X[t], X[h])), "an edge is not a feasible move"
    a, b = G.canonical_segments(t, h)
    seg_a, seg_b = G.segments(live)
    assert np.array_equal(seg_a, a) and np.array_equal(seg_b, b), "stored segments differ"
    if G.times is not None:
        t_a, t_b = G.segment_times(live)
        want_a, want_b = G.orient_times(X[t], X[h])
        assert np.array_equal(t_a, want_a) and np.array_equal(t_b, want_b), "stored times differ"
    blocked = _blocked(P, X[t], X[h])
    pdi = np.zeros(live.size)
    nw = ~w
    if np.any(nw):
        times = G.orient_times(X[t[nw]], X[h[nw]])
        pdi[nw] = P.cost.pdi(*with_times(P.cost, a[nw], b[nw], times))
    want = np.where(blocked, INF, d * (1.0 + pdi))
    got = G.cost[live]
    same_inf = np.isinf(want) == np.isinf(got)
    assert np.all(same_inf), f"blocked flags differ on edges {live[~same_inf][:5]}"
    f = np.isfinite(want)
    assert np.allclose(got[f], want[f], rtol=rtol, atol=0), "stored costs differ from scratch"

    # 9. neighbour sets
    for v in nodes.tolist():
        for e in G.out_edges[v]:
            assert G.tail[e] == v
    outs = np.zeros(m, dtype=np.int64)
    ins = np.zeros(m, dtype=np.int64)
    for v in nodes.tolist():
        oe = np.asarray(G.out_edges[v], dtype=np.int64)
        ie = np.asarray(G.in_edges[v], dtype=np.int64)
        oe = oe[G.alive[oe]]
        ie = ie[G.alive[ie]]
        outs[oe] += 1
        ins[ie] += 1
        assert np.all(G.head[ie] == v)
    assert np.all(outs[live] == 1) and np.all(ins[live] == 1), "a live edge is not in N+ and N-"
    orig = G.original[:m] & alive_n[G.tail[:m]]  # (edges of retired tails left with them)
    recycled = np.zeros(m, dtype=bool)
    recycled[G._free_edges] = True
    for part in G._dead_edges:
        recycled[part] = True
    assert np.all(G.alive[:m][orig & ~recycled]), "an original (N0+) edge was culled"

    # 10. queue
    latest = {}
    for k1, k2, ver, v in P._Q:
        if G.in_queue[v] and ver == G.queue_version[v]:
            latest[v] = (k1, k2)
    inq = set(np.flatnonzero(G.in_queue[:n]).tolist())
    assert inq == set(latest), "queue flags do not match the heap"
    assert P._n_queued == len(inq), "the queue count is off"
    for v, k in latest.items():
        kv = P.key(v)
        assert k == kv, f"stale key for {v}: {k} vs {kv}"

    # 11. the robot's path is free
    path = P.path()
    if path.shape[0] >= 2:
        hit = _blocked(P, path[:-1], path[1:])
        assert not np.any(hit), "the robot's path touches an obstacle"


def dijkstra_oracle(snapshot: dict) -> np.ndarray:
    """``(n,)`` shortest-path cost to the root of every node of ``snapshot`` (``inf`` where none
    is finite, free ids included): a plain heap Dijkstra over the reversed live edges and
    their stored costs, independent of the planner's SciPy rebuild (invariant 7)."""
    n = len(snapshot["lmc"])
    adj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for (t, h), w in zip(snapshot["edges"].tolist(), snapshot["edge_cost"].tolist()):
        if w < INF:
            adj[h].append((t, w))
    dist = np.full(n, INF)
    dist[snapshot["root"]] = 0.0
    pq = [(0.0, snapshot["root"])]
    while pq:
        d, u = heapq.heappop(pq)
        if d > dist[u]:
            continue
        for t, w in adj[u]:
            if d + w < dist[t]:
                dist[t] = d + w
                heapq.heappush(pq, (d + w, t))
    return dist


def check_optimal(planner: RRTX, rtol: float = 1e-9) -> None:
    """Drain the queue (``reduce(drain=True)``; run with epsilon = 0), check every invariant,
    and every ``lmc`` against :func:`dijkstra_oracle` to ``rtol (1 + D*)``."""
    planner.reduce(drain=True)
    check_invariants(planner, drained=True)
    snap = planner.snapshot()
    want = dijkstra_oracle(snap)
    got = snap["lmc"]
    assert np.array_equal(np.isinf(got), np.isinf(want)), "reachability differs from Dijkstra"
    f = np.isfinite(want)
    assert np.all(np.abs(got[f] - want[f]) <= rtol * (1.0 + want[f])), "lmc differs from Dijkstra"
