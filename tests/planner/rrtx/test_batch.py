"""Batch growth (``RRTX._insert_batch``) against one-by-one insertion and from-scratch rules.

A batch of states is inserted into one planner; a twin planner with the same graph inserts the
same states one by one (``extend``, ``rewire_neighbors``, ``reduce_inconsistency``, Alg 1) in
the batch's order with the same ball radius. After a drain both must hold the same edges and
the same shortest-path tree, each equal to an independent heap Dijkstra over its graph
(``dijkstra_oracle``), and the batch's edges must be exactly the r-disc edges (recomputed by
brute force) of its nodes.
"""

import math

import numpy as np
import pytest

import hrdanger as hd
from planner import (
    RRTX,
    DangerCost,
    Disc,
    Euclidean2D,
    HumanRect,
    Polygon,
    RadialDangerCost,
    SpaceTime,
)
from planner.costs import gated_pdi
from planner.obstacles import humans_hit_boxed, point_segment_distance, segments_in_collision
from planner.rrtx.algorithm import _static_hits
from planner.rrtx.invariants import check_invariants, check_optimal, dijkstra_oracle

BOUNDS = ((0.0, 10.0), (0.0, 10.0))
HUMANS = np.array([[4.0, 3.0, 0.5], [6.5, 7.0, -2.0], [2.5, 7.5, 1.5]])


def _space(kind):
    return Euclidean2D(BOUNDS) if kind == "plane" else SpaceTime(BOUNDS, horizon=30.0)


def _cost(kind):
    if kind == "sm-timed":  # the timed danger: the costs see the edges' times
        return DangerCost(hd.load_models()["sm_timed"], timed=True, warm=False)
    # (warm=False: the kernels a case runs compile when it runs them)
    return None if kind == "length" else DangerCost(hd.load_models()["sm_calibrated"], warm=False)


def _planner(space, cost, delta, rebuild, n):
    """A planner grown one sample at a time to ``n`` samples, pedestrians present; a batch
    repairs its tree by a rebuild (``rebuild = inf``) or by propagation (0)."""
    p = RRTX(
        _space(space),
        (1.0, 1.0),
        (9.0, 9.0),
        [Disc((5.0, 5.0), 1.0)],
        cost=_cost(cost),
        epsilon=0.0,
        seed=7,
        delta=delta,
        growth_rebuild=rebuild,
    )
    p.set_humans(HUMANS, time=0.0)
    p.grow(n, batch=1)
    p.reduce(drain=True)
    return p


def _edges(p):
    """``{(tail, head): original}`` of the live edges."""
    G = p._graph
    live = G.live_edges()
    return dict(zip(zip(G.tail[live].tolist(), G.head[live].tolist()), G.original[live].tolist()))


def _r_disc_pairs(p, ids, r, fallback):
    """The directed edges the r-disc rule gives the new nodes ``ids`` by brute force: every
    feasible move between a new node and any other live node within ``r`` (the root at the end
    of time excluded: only waits reach it), the fallback node for a node with none; pairs
    within 1e-9 of ``r`` are ambiguous and returned apart."""
    G = p._graph
    sp = p.space
    alive = np.flatnonzero(G.node_alive[: G.n])
    if sp.is_spacetime:
        alive = alive[alive != p._root]
    want, edge = set(), set()
    for v, j in zip(ids.tolist(), fallback.tolist()):
        d = np.linalg.norm(sp.embed(G.states[alive]) - sp.embed(G.states[v]), axis=1)
        sure = alive[(d <= r - 1e-9) & (alive != v)]
        amb = alive[np.abs(d - r) < 1e-9].tolist()
        edge |= {(v, u) for u in amb} | {(u, v) for u in amb}
        if sure.size == 0 and not np.any(np.abs(d - r) < 1e-9):
            sure = np.array([j])
        for u in sure.tolist():
            if sp.valid_move(G.states[v], G.states[u]):
                want.add((v, u))
            if sp.valid_move(G.states[u], G.states[v]):
                want.add((u, v))
    return want, edge


def _same_edges_but_culls(A, B):
    """The two planners hold the same live edges with the same original/running flags, but
    for running edges longer than the ball radius: Alg 3 culls those when it next culls their
    tail, which the two orders of work reach at different times (a rebuild culls all at once).
    Such edges arise from the fallback to the nearest node, which a sample steered to exactly
    ``delta`` from it lies at, give or take rounding."""
    ea, eb = _edges(A), _edges(B)
    G = A._graph
    r = A.radius()
    assert r == B.radius()
    for e in set(ea) ^ set(eb):
        orig = ea.get(e, eb.get(e))
        length = float(A.space.distance(G.states[e[0]], G.states[e[1]]))
        assert not orig and length > r, f"edge {e} (length {length}, r {r}) in one graph only"
    assert all(ea[e] == eb[e] for e in set(ea) & set(eb)), "original/running flags differ"


def _tied(p, v):
    """Whether ``v``'s best and second-best parents are within 1e-9 of each other."""
    G = p._graph
    es = G.n_plus(v)
    c = np.sort(G.cost[es] + G.lmc[G.head[es]])
    return c.size > 1 and c[1] - c[0] <= 1e-9 * (1.0 + c[0])


@pytest.mark.parametrize(
    "space, cost",
    [
        ("plane", "length"),
        ("plane", "sm"),
        ("spacetime", "length"),
        ("spacetime", "sm"),
        ("spacetime", "sm-timed"),
    ],
)
@pytest.mark.parametrize("rebuild", [math.inf, 0.0], ids=["rebuild", "propagate"])
def test_batch_equals_one_by_one_insertion_of_the_same_states(space, cost, rebuild):
    """Same states, same radius: the batch and one-by-one insertion give the same edges (with
    the same original/running flags), and after a drain the same cost-to-goal for every node
    (the Dijkstra optimum over that graph, to 1e-9) and the same parents where not tied."""
    delta, n, k = (0.8, 150, 80) if space == "plane" else (2.5, 300, 150)
    A = _planner(space, cost, delta, rebuild, n)
    B = _planner(space, cost, delta, rebuild, n)
    np.testing.assert_array_equal(A._graph.states[: A._graph.n], B._graph.states[: B._graph.n])
    X, near = A._draw_batch(k)
    r = A.batch_radius(X.shape[0])
    # the regime where no cull can drop an edge: every radius of the run is delta
    assert r == delta and A.radius() == delta
    ids = A._insert_batch(X, near, r)
    assert ids.size >= 20
    # one by one, in the batch's order, each with the same radius and fallback node
    row = {tuple(x): i for i, x in enumerate(X.tolist())}
    for v in ids.tolist():
        i = row[tuple(A._graph.states[v].tolist())]
        u = B.extend(X[i], r, nearest=int(near[i]))
        assert u == v, "one by one, the state found no parent or another id"
        B.rewire_neighbors(u)
        B._graph.g[u] = B._graph.lmc[u]
        B.reduce_inconsistency()
    _same_edges_but_culls(A, B)
    want, edge = _r_disc_pairs(
        A, ids, r, near[[row[tuple(A._graph.states[v].tolist())] for v in ids]]
    )
    new = set(ids.tolist())
    got = {e for e in _edges(A) if e[0] in new or e[1] in new}
    assert want <= got and got - want <= edge, "the batch's edges are not the r-disc edges"
    for P in (A, B):
        check_optimal(P)  # drain, every invariant, every lmc against the oracle
    a, b = A.snapshot(), B.snapshot()
    D = dijkstra_oracle(a)
    f = np.isfinite(D)
    np.testing.assert_array_equal(np.isfinite(b["lmc"]), f)
    assert np.all(np.abs(a["lmc"][f] - b["lmc"][f]) <= 1e-9 * (1.0 + D[f]))
    differ = np.flatnonzero(a["parent"] != b["parent"])
    assert all(_tied(A, int(v)) for v in differ), "parents differ where costs are not tied"


@pytest.mark.parametrize("space", ["plane", "spacetime"])
def test_batch_edges_follow_the_r_disc_rule_below_delta(space):
    """With the default ``delta`` and a graph large enough that ``r < delta``, steered samples
    may have empty near sets: the batch's edges are still exactly the r-disc edges plus the
    fallback edge to the node a lonely sample was steered towards, and after a drain every
    ``lmc`` is the Dijkstra optimum of the graph the batch built."""
    p = RRTX(_space(space), (1.0, 1.0), (9.0, 9.0), [Disc((5.0, 5.0), 1.0)], epsilon=0.0, seed=3)
    p.grow(600)
    p.reduce(drain=True)
    X, near = p._draw_batch(200)
    r = p.batch_radius(X.shape[0])
    assert r < p.delta
    ids = p._insert_batch(X, near, r)
    assert ids.size > 50
    row = {tuple(x): i for i, x in enumerate(X.tolist())}
    fb = near[[row[tuple(p._graph.states[v].tolist())] for v in ids]]
    want, edge = _r_disc_pairs(p, ids, r, fb)
    new = set(ids.tolist())
    got = {e for e in _edges(p) if e[0] in new or e[1] in new}
    assert got - want <= edge, "the batch added edges the r-disc rule does not give"
    # the repair culls (Alg 3) running edges longer than the radius of the grown graph: a
    # running edge leads from the earlier node of its pair (graph nodes before the batch's,
    # the batch's in their insertion order) to the later
    rank = {v: i for i, v in enumerate(ids.tolist())}
    for t, h in want - got:
        length = float(p.space.distance(p._graph.states[t], p._graph.states[h]))
        assert rank.get(t, -1) < rank.get(h, -1) and length > p.radius(), (
            f"r-disc edge {(t, h)} (length {length}) missing, and no cull explains it"
        )
    check_invariants(p)
    check_optimal(p)


def _same_graph(A, B):
    """The two planners hold the same nodes, edges and tree, bit for bit."""
    a, b = A.snapshot(), B.snapshot()
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)
    assert _edges(A) == _edges(B)


@pytest.mark.parametrize("space, cost", [("plane", "length"), ("spacetime", "sm")])
def test_a_growth_prepared_during_a_recost_equals_one_grown_after_it(space, cost):
    """``grow_start`` inside ``set_humans`` (its ``meanwhile``) then ``grow_finish`` builds
    what ``set_humans`` then ``grow`` builds from the same state: the same samples (the same
    random draws), edges, costs and tree, bit for bit, though the new edges were tested and
    costed before the pedestrians' re-cost was stored and the tree repaired."""
    A = _planner(space, cost, 0.8 if space == "plane" else 2.5, math.inf, 300)
    B = _planner(space, cost, 0.8 if space == "plane" else 2.5, math.inf, 300)
    assert A.v_bot >= 0  # a robot with a target: the growth can be prepared
    moved = HUMANS + np.array([0.6, -0.4, 0.3])
    held = []
    for step in range(3):
        A.set_humans(moved, time=0.1 * step, meanwhile=lambda: held.append(A.grow_start(40, 2)))
        assert len(held) == step + 1 and held[-1].candidates is not None
        added = A.grow_finish(held[-1])
        B.set_humans(moved, time=0.1 * step)
        assert B.grow(40, min_batch=2) == added > 0
        moved = moved + np.array([0.3, 0.2, 0.0])
    _same_graph(A, B)
    check_invariants(A)


def test_grow_start_prepares_only_one_batch_for_a_robot_with_a_target():
    p = RRTX(Euclidean2D(BOUNDS), (1.0, 1.0), (9.0, 9.0), seed=1)
    assert p.v_bot < 0 and p.grow_start(20, 2) is None  # the start may join: not prepared
    p.grow(400)
    assert p.v_bot >= 0
    assert p.grow_start(1, 2) is None  # fewer than min_batch: one at a time in grow
    assert p.grow_start(p.grow_batch + 1, 2) is None  # more than one batch
    assert p.grow_start(20, 2) is not None
    q = RRTX(Euclidean2D(BOUNDS), (1.0, 1.0), (9.0, 9.0), seed=1, informed=True)
    q.grow(400)
    assert q.v_bot >= 0 and q.grow_start(20, 2) is None  # informed: drawn from the repaired tree


def test_a_robot_that_lost_its_target_gets_the_start_tried_after_a_prepared_batch():
    """The start joins no prepared batch (the robot had a target); when the re-cost in
    between leaves it without one, ``grow_finish`` draws the start as the batch would have
    and tries it alone: the robot's state becomes a node and its target."""
    p = RRTX(Euclidean2D(BOUNDS), (1.0, 1.0), (9.0, 9.0), seed=2, start_bias=1.0)
    p.grow(300)
    batch = p.grow_start(20, 2)
    assert batch is not None and not batch.start
    p.robot_state = np.array([3.0, 2.0])  # (the re-cost's effect, played by hand)
    p._start_state = p.robot_state.copy()
    p.v_bot = -1
    p.grow_finish(batch)
    assert p.v_bot >= 0 and np.array_equal(p._graph.states[p.v_bot], [3.0, 2.0])


def test_grow_batch_argument_is_checked():
    p = RRTX(Euclidean2D(BOUNDS), (1.0, 1.0), (9.0, 9.0))
    with pytest.raises(ValueError, match="batch must be >= 1, got 0"):
        p.grow(10, batch=0)
    with pytest.raises(ValueError, match="grow_batch must be an integer >= 1, got 0"):
        RRTX(Euclidean2D(BOUNDS), (1.0, 1.0), (9.0, 9.0), grow_batch=0)


def test_the_repair_mode_follows_growth_rebuild():
    """``growth_rebuild = inf`` settles every batch by a rebuild, 0 never (propagation)."""
    for value, rebuilds in ((math.inf, True), (0.0, False)):
        p = RRTX(Euclidean2D(BOUNDS), (1.0, 1.0), (9.0, 9.0), epsilon=0.0, growth_rebuild=value)
        p.grow(300)
        assert (p.n_growth_rebuilds > 0) == rebuilds and p.n_rebuilds == 0
        check_invariants(p)
        check_optimal(p)
    with pytest.raises(ValueError, match="growth_rebuild must be >= 0, got -1"):
        RRTX(Euclidean2D(BOUNDS), (1.0, 1.0), (9.0, 9.0), growth_rebuild=-1)


def test_boxed_pedestrian_test_equals_the_obstacle_test():
    """The batch's pedestrian test (pairs whose bounding boxes overlap, then the exact pair
    test) flags exactly the segments ``segments_in_collision`` finds against the rectangles."""
    rng = np.random.default_rng(5)
    a = rng.uniform(0, 10, (4000, 2))
    b = a + rng.uniform(-2.5, 2.5, (4000, 2))
    b[:50] = a[:50]  # zero-length segments (waits) too
    humans = [HumanRect(q) for q in np.c_[rng.uniform(1, 9, (7, 2)), rng.uniform(-3, 3, 7)]]
    want = segments_in_collision(a, b, humans, 0.2)
    assert 100 < want.sum() < 3900
    np.testing.assert_array_equal(humans_hit_boxed(a, b, humans, 0.2), want)
    assert not humans_hit_boxed(a, b, [], 0.2).any()


def test_boxed_static_hits_equal_the_exhaustive_count():
    """The insertion's static test (the exact test only for segments whose bounding box meets
    an obstacle's inflated bounding square) counts exactly the obstacles each segment hits
    when every obstacle tests every segment, also for segments that graze the inflated
    obstacles (ends placed at distance ``radius + robot_radius`` from a disc's centre)."""
    rng = np.random.default_rng(7)
    obstacles = [Disc((3.0, 3.0), 0.5), Disc((6.0, 7.0), 0.1)]
    obstacles += [Polygon([(1.0, 6.0), (2.0, 6.0), (2.0, 8.0), (1.0, 8.0)])]
    obstacles += [Polygon([(7.0, 1.0), (9.0, 1.5), (8.0, 3.0)])]
    a = rng.uniform(-1, 10, (4000, 2))
    b = a + rng.uniform(-2.0, 2.0, (4000, 2))
    b[:50] = a[:50]  # zero-length segments (waits) too
    phi = rng.uniform(0, 2 * np.pi, 200)  # grazing: an end on the inflated circle
    a[50:250] = (3.0, 3.0) + 0.7 * np.c_[np.cos(phi), np.sin(phi)]
    want = sum(ob.hits(a, b, 0.2).astype(np.int32) for ob in obstacles)
    assert 100 < np.count_nonzero(want) < 3900 and want.max() >= 1
    np.testing.assert_array_equal(_static_hits(a, b, obstacles, 0.2), want)
    assert not _static_hits(a, b, [], 0.2).any()


def test_gated_pdi_equals_the_exhaustive_gate():
    """``gated_pdi`` (the exact segment-circle distance only where bounding boxes meet) gives
    the PDIs of exactly the segments within a gate circle, and 0 elsewhere."""
    cost = RadialDangerCost()
    cost.set_humans(np.array([[3.0, 3.0, 0.0], [7.0, 6.0, 1.0]]))
    rng = np.random.default_rng(6)
    a = rng.uniform(0, 10, (3000, 2))
    b = a + rng.uniform(-2.0, 2.0, (3000, 2))
    near = np.zeros(3000, dtype=bool)
    for c, r in cost.gates():
        near |= point_segment_distance(c, a, b) <= r
    assert 0 < near.sum() < 3000
    want = np.zeros(3000)
    want[near] = cost.pdi(a[near], b[near])
    np.testing.assert_array_equal(gated_pdi(cost, a, b), want)


def test_space_time_batch_samples_lie_in_the_reachable_cone():
    """``SpaceTime.sample_many``: the usable samples are reachable from the robot at
    ``v_max`` and reach the goal at ``v_max`` by the window's end; the others are not."""
    sp = SpaceTime(BOUNDS, horizon=8.0)
    robot, end = np.array([1.0, 1.0, 2.0]), np.array([9.0, 9.0, 9.0])
    X, ok = sp.sample_many(np.random.default_rng(0), 5000, robot, end)
    lo = robot[2] + np.linalg.norm(X[:, :2] - robot[:2], axis=1) / sp.v_max
    hi = end[2] - np.linalg.norm(X[:, :2] - end[:2], axis=1) / sp.v_max
    np.testing.assert_array_equal(ok, hi > lo)
    assert 0.2 < ok.mean() < 0.95
    assert np.all((X[ok, 2] >= lo[ok]) & (X[ok, 2] <= hi[ok]))
    assert np.all(sp.in_bounds(X))
