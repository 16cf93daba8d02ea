"""The invariants of RRTX (docs/rrtx.md, "Checks"), recomputed from scratch.

:func:`check_invariants` is the tests' white-box check of a planner: it reads the planner's
private graph and queue (it belongs to the package) and recomputes what it can from the
geometry, the obstacles and the cost object.
"""

from __future__ import annotations

import math

import numpy as np

from planner.obstacles import segments_in_collision
from planner.rrtx.algorithm import RRTX

__all__ = ["check_invariants"]

INF = math.inf


def _blocked(P: RRTX, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The moves from states ``A`` to ``B`` (``(k, D)``) that touch an obstacle or a pedestrian
    now: the pedestrians' rectangles for all times (method §8), or walking on at their
    velocities in the planner's ``predict_humans`` mode."""
    if P.predict_humans is None:
        return segments_in_collision(A[:, :2], B[:, :2], P._obstacles + P._humans, P.robot_radius)
    static = segments_in_collision(A[:, :2], B[:, :2], P._obstacles, P.robot_radius)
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
    free (11). ``drained`` (with epsilon = 0) also checks ``g == lmc`` everywhere.
    """
    P = planner
    G = P._graph
    n, m = G.n, G.m
    sp = P.space
    root = P._root
    X = G.states[:n]
    par = G.parent[:n]
    g, lmc = G.g[:n], G.lmc[:n]

    # 1. tree structure
    assert par[root] == -1, "the root has a parent"
    for v in range(n):
        for c in G.children[v]:
            assert par[c] == v, f"child {c} of {v} has parent {par[c]}"
        p = par[v]
        if p >= 0:
            assert v in G.children[p], f"{v} is missing from children of its parent {p}"
            e = G.parent_edge[v]
            assert G.tail[e] == v and G.head[e] == p, f"parent edge of {v} is not {v}->{p}"
            assert G.alive[e], f"parent edge of {v} is not live"
            if sp.is_spacetime:
                assert X[p, 2] < X[v, 2], f"time does not decrease from {v} to its parent {p}"
    depth_ok = np.zeros(n, dtype=bool)
    depth_ok[root] = True
    for v in range(n):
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

    # 3, 5. g >= lmc; consistency outside Q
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
    lone = (par < 0) & (np.arange(n) != root)
    assert np.all(lmc[lone] == INF), f"parentless nodes with finite lmc: {np.flatnonzero(lone)[:5]}"

    # 8. stored costs from scratch
    live = np.flatnonzero(G.alive[:m])
    t, h = G.tail[live], G.head[live]
    w = G.waiting[live]
    d = np.where(w, 0.0, sp.distance(X[t], X[h]))
    assert np.allclose(G.length[live], d, rtol=1e-12, atol=1e-12), "stored lengths differ"
    assert np.all(w | sp.valid_move(X[t], X[h])), "an edge is not a feasible move"
    lo, hi = np.minimum(t, h), np.maximum(t, h)
    a, b = X[lo, :2], X[hi, :2]
    blocked = _blocked(P, X[t], X[h])
    pdi = np.zeros(live.size)
    nw = ~w
    if np.any(nw):
        pdi[nw] = P.cost.pdi(a[nw], b[nw])
    want = np.where(blocked, INF, d * (1.0 + pdi))
    got = G.cost[live]
    same_inf = np.isinf(want) == np.isinf(got)
    assert np.all(same_inf), f"blocked flags differ on edges {live[~same_inf][:5]}"
    f = np.isfinite(want)
    assert np.allclose(got[f], want[f], rtol=rtol, atol=0), "stored costs differ from scratch"

    # 9. neighbour sets
    for v in range(n):
        for e in G.out_edges[v]:
            assert G.tail[e] == v
    outs = np.zeros(m, dtype=np.int64)
    ins = np.zeros(m, dtype=np.int64)
    for v in range(n):
        oe = np.asarray(G.out_edges[v], dtype=np.int64)
        ie = np.asarray(G.in_edges[v], dtype=np.int64)
        oe = oe[G.alive[oe]]
        ie = ie[G.alive[ie]]
        outs[oe] += 1
        ins[ie] += 1
        assert np.all(G.head[ie] == v)
    assert np.all(outs[live] == 1) and np.all(ins[live] == 1), "a live edge is not in N+ and N-"
    assert np.all(G.alive[:m][G.original[:m]]), "an original (N0+) edge was culled"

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
