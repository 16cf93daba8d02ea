"""RRTX: the invariants of docs/rrtx.md after every operation, and a Dijkstra oracle.

The oracle (``planner.rrtx.invariants.dijkstra_oracle``) is an independent heap Dijkstra from
the root over the reversed live edges of the snapshot (their stored costs, which
``check_invariants`` separately recomputes from scratch): after ``reduce(drain=True)`` with
epsilon = 0 every ``lmc`` is the shortest-path cost.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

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
from planner.obstacles import segments_in_collision
from planner.rrtx.humans import human_hit_edges
from planner.rrtx.invariants import check_invariants, check_optimal, dijkstra_oracle

BOUNDS = ((0.0, 10.0), (0.0, 10.0))


dijkstra = dijkstra_oracle  # an independent heap Dijkstra over the snapshot's live edges
assert_optimal = check_optimal  # drain (epsilon = 0), invariants, every lmc against it


def make(space, cost=None, seed=0, n=400, obstacles=None, epsilon=0.0, rebuild=0.1):
    obstacles = [Disc((5.0, 5.0), 1.0)] if obstacles is None else obstacles
    p = RRTX(
        space,
        (1.0, 1.0),
        (9.0, 9.0),
        obstacles,
        cost=cost,
        epsilon=epsilon,
        seed=seed,
        rebuild_fraction=rebuild,
    )
    p.grow(n)
    return p


SPACES = {"plane": Euclidean2D(BOUNDS), "spacetime": SpaceTime(BOUNDS, horizon=30.0)}


def _costs():
    return {
        "length": None,
        "radial": RadialDangerCost(),
        # (warm=False: the kernels a scenario runs compile when it runs them)
        "sm": DangerCost(hd.StochasticModel(), warm=False),  # in space-time: along its length
        "sm-spatial": DangerCost(hd.StochasticModel(), sampling="spatial", warm=False),
        "sm-timed": DangerCost(
            hd.TimedStochasticModel(hd.StochasticModel(), sigma_v=0.2), timed=True, warm=False
        ),
    }


# Cost changes propagated node by node (never rebuild) or by one Dijkstra (always rebuild).
MODES = {"propagate": np.inf, "rebuild": 0.0}


@pytest.mark.parametrize(
    "space, cost",
    [(s, c) for s in SPACES for c in ("length", "radial", "sm")]
    # the space-time samplings of method §5b: the paper's spatial one and the timed cost
    + [("spacetime", "sm-spatial"), ("spacetime", "sm-timed")],
)
@pytest.mark.parametrize("mode", MODES)
def test_invariants_and_oracle_through_a_scenario(space, cost, mode):
    """Obstacles appear and vanish, pedestrians move (blocking and re-costing edges), the
    robot moves and the graph grows; invariants after each step (the stored costs against
    costs recomputed from scratch, with the edges' times for a cost that uses them),
    optimality after drains."""
    p = make(SPACES[space], _costs()[cost], seed=3, n=350, rebuild=MODES[mode])
    check_invariants(p)
    assert_optimal(p)
    assert p.v_bot >= 0 and p.path().shape[0] >= 2
    rng = np.random.default_rng(0)
    added = []
    humans = np.c_[rng.uniform(2, 8, (3, 2)), rng.uniform(-3, 3, 3)]
    for it in range(4):
        add = [Disc(rng.uniform(2, 8, 2), rng.uniform(0.3, 0.8))]
        if it == 2:
            add.append(Polygon([(6.0, 2.0), (7.0, 2.0), (7.0, 3.5), (6.2, 3.0)]))
        remove = added[:1] if it % 2 else []
        for ob in remove:
            added.remove(ob)
        added += add
        p.update_obstacles(add=add, remove=remove)
        check_invariants(p)
        assert_optimal(p)
        humans[:, :2] += 0.3 * np.c_[np.cos(humans[:, 2]), np.sin(humans[:, 2])]
        p.set_humans(humans, time=0.1 * it)
        check_invariants(p)
        assert_optimal(p)
        p.move_robot(0.4)
        check_invariants(p)
        p.grow(15)
        check_invariants(p)
        assert_optimal(p)
    p.set_humans(np.zeros((0, 3)), time=1.0)  # everyone leaves: costs come back to lengths
    assert_optimal(p)
    s = p.snapshot()
    fin = np.isfinite(s["edge_cost"])
    np.testing.assert_allclose(s["edge_cost"][fin], s["edge_length"][fin], rtol=1e-15)
    if mode == "propagate":
        assert p.n_rebuilds == 0
    else:
        assert p.n_rebuilds > 0


@pytest.mark.parametrize("space", SPACES)
def test_rebuild_and_propagation_agree_in_lazy_mode(space):
    """Same graph, same walkers, lazy mode with epsilon > 0: the planner that rebuilds (0) and
    the one that propagates (inf) keep every invariant; the robot's cost is a path cost (never
    below the oracle's), and the rebuilt tree is the oracle's exactly (both modes are checked
    against the oracle with epsilon = 0 in the scenario test)."""
    walk = np.array([[3.0, 2.0, 0.7], [7.0, 6.0, -2.0], [5.0, 8.0, 3.0]])
    ps = {
        m: make(SPACES[space], RadialDangerCost(), seed=4, n=300, epsilon=0.05, rebuild=r)
        for m, r in MODES.items()
    }
    for k in range(4):
        poses = walk.copy()
        poses[:, :2] += 0.3 * k * np.c_[np.cos(walk[:, 2]), np.sin(walk[:, 2])]
        for p in ps.values():
            p.set_humans(poses, time=0.1 * k)
            p.reduce()
            check_invariants(p)
            snap = p.snapshot()
            want, lmc = dijkstra(snap), snap["lmc"]
            # the rebuild is exact; propagation is epsilon-consistent along the robot's path
            assert lmc[p.v_bot] >= want[p.v_bot] * (1 - 1e-12)
            if p.rebuild_fraction == 0.0:
                np.testing.assert_array_equal(np.isinf(lmc), np.isinf(want))
                f = np.isfinite(want)
                assert np.all(np.abs(lmc[f] - want[f]) <= 1e-9 * (1 + want[f]))
    assert ps["rebuild"].n_rebuilds == 4 and ps["propagate"].n_rebuilds == 0


def test_unchanged_costs_are_skipped():
    """Seeing the same pedestrians again changes no cost (bit-identical): no rebuild even
    with rebuild_fraction = 0, nothing queued, the tree as it was."""
    p = make(SPACES["spacetime"], RadialDangerCost(), seed=6, n=250, rebuild=0.0)
    poses = np.array([[4.0, 4.0, 0.3], [6.0, 7.0, 2.0]])
    p.set_humans(poses, time=0.0)
    p.reduce(drain=True)
    before = {k: p.snapshot()[k] for k in ("g", "lmc", "parent")}
    n_rebuilds = p.n_rebuilds
    p.set_humans(poses.copy(), time=0.1)
    assert p.n_rebuilds == n_rebuilds
    p.reduce(drain=True)
    after = p.snapshot()
    for k, v in before.items():
        np.testing.assert_array_equal(after[k], v)
    check_invariants(p, drained=True)


def test_rebuild_keeps_the_waiting_chain_and_cut_off_nodes():
    """A rebuild in space-time: the goal copies keep lmc = 0 through their zero-cost waits into
    the root (explicit zeros stay arcs), and nodes a wall cuts off end at lmc = inf, no parent."""
    wall = Polygon([(0.0, 5.0), (10.0, 5.0), (10.0, 5.5), (0.0, 5.5)])
    p = make(SPACES["spacetime"], seed=7, n=250, rebuild=0.0)
    p.update_obstacles(add=[wall])
    assert p.n_rebuilds == 1
    check_invariants(p, drained=True)
    s = p.snapshot()
    goal_nodes = s["goal_nodes"]
    assert np.all(s["lmc"][goal_nodes] == 0.0)
    assert np.all(s["parent"][goal_nodes[1:]] == goal_nodes[0])
    below = s["node_alive"] & (s["states"][:, 1] < 5.0 - p.robot_radius)
    assert np.all(np.isinf(s["lmc"][below])) and np.all(s["parent"][below] == -1)
    assert_optimal(p)


@pytest.mark.parametrize("space", SPACES)
def test_lazy_mode_keeps_the_robot_node_optimal(space):
    """Without a drain (epsilon = 0), the robot's node still gets its shortest-path cost."""
    p = make(SPACES[space], RadialDangerCost(), seed=5, n=300)
    rng = np.random.default_rng(1)
    for _ in range(3):
        p.set_humans(np.c_[rng.uniform(2, 8, (4, 2)), rng.uniform(-3, 3, 4)])
        check_invariants(p)
        snap = p.snapshot()
        want = dijkstra(snap)[p.v_bot]
        assert snap["lmc"][p.v_bot] == pytest.approx(want, rel=1e-9)


def test_static_run_never_raises_the_robot_cost():
    p = RRTX(Euclidean2D(BOUNDS), (1, 1), (9, 9), [Disc((5, 5), 1.5)], epsilon=0.0, seed=2)
    costs = []
    for _ in range(30):
        p.grow(20)
        costs.append(p.path_cost())
    costs = np.array(costs)
    f = np.isfinite(costs)
    assert f[-1] and np.all(np.diff(costs[f]) <= 1e-12)
    # Far above the straight line through the disc, and not absurdly long.
    assert np.hypot(8, 8) < costs[-1] < 1.3 * np.hypot(8, 8)


def test_blocked_edges_come_back_with_their_length():
    p = make(SPACES["plane"], seed=1, n=300)
    p.reduce()
    before = p.snapshot()
    wall = Polygon([(0.0, 4.0), (10.0, 4.0), (10.0, 4.3), (0.0, 4.3)])  # cuts the map
    p.update_obstacles(add=[wall])
    check_invariants(p)
    assert p.path().shape[0] == 0 and p.path_cost() == np.inf  # unreachable: the robot waits
    state = p.robot_state.copy()
    p.move_robot(1.0)
    np.testing.assert_array_equal(p.robot_state, state)
    p.update_obstacles(remove=[wall])
    assert_optimal(p)
    after = p.snapshot()
    # Original (N0+) edges are never culled, so every original edge is back at its length.
    key = lambda s: {tuple(e): c for e, c in zip(s["edges"].tolist(), s["edge_cost"])}  # noqa: E731
    kb, ka = key(before), key(after)
    common = [e for e in ka if e in kb]
    assert len(common) >= 0.9 * len(kb)  # the original edges are all still there
    for e in common:
        assert ka[e] == kb[e]


def test_new_target_when_the_robot_node_is_cut_off():
    p = make(SPACES["plane"], seed=4, n=400, obstacles=[])
    p.reduce()
    p.move_robot(0.05)
    while np.linalg.norm(p.robot_state - p.snapshot()["states"][p.v_bot]) < 0.4:
        p.move_robot(0.05)  # between two nodes, clear of the blocker below
    old = p.v_bot
    blocker = Disc(p.snapshot()["states"][old, :2], 0.05)
    p.update_obstacles(add=[blocker])
    check_invariants(p)
    assert p.v_bot != old and np.isfinite(p.path_cost())
    assert_optimal(p)


@pytest.mark.parametrize("space", SPACES)
def test_robot_reaches_the_goal_along_the_tree(space):
    p = make(SPACES[space], seed=6, n=500, obstacles=[])
    p.reduce()
    sp = p.space
    prev = p.robot_state.copy()
    for _ in range(400):
        p.move_robot(0.1)
        step = p.robot_state - prev
        if sp.is_spacetime:
            assert step[2] == pytest.approx(0.1)  # the robot's clock runs with time
            assert np.linalg.norm(step[:2]) <= sp.v_max * 0.1 + 1e-9
        else:
            assert np.linalg.norm(step) <= sp.v_max * 0.1 + 1e-9
        prev = p.robot_state.copy()
    np.testing.assert_allclose(p.robot_state[:2], [9.0, 9.0], atol=1e-9)


def test_snapshot_shapes():
    p = make(SPACES["spacetime"], seed=0, n=400)
    s = p.snapshot()
    n = s["states"].shape[0]
    assert s["states"].shape == (n, 3)
    assert s["g"].shape == s["lmc"].shape == s["parent"].shape == (n,)
    m = s["edges"].shape[0]
    assert s["edges"].shape == (m, 2) and s["edge_cost"].shape == (m,)
    assert s["root"] == 0 and 0 <= s["robot"] < n
    # Goal copies wait for free into the root, the goal at the end of time (method §8).
    g = s["goal_nodes"]
    np.testing.assert_array_equal(s["states"][g, :2], np.tile([9.0, 9.0], (len(g), 1)))
    assert np.all(s["lmc"][g] == 0.0)
    assert s["states"][s["root"], 2] == np.inf and np.all(np.diff(s["states"][g[1:], 2]) > 0)
    assert np.all(s["parent"][g[1:]] == s["root"])


@pytest.mark.parametrize("space", SPACES)
@pytest.mark.parametrize(
    "start, goal, match",
    [
        ((5.0, 5.0), (9.0, 9.0), "start"),
        ((1.0, 1.0), (5.2, 5.0), "goal"),
        ((-1.0, 1.0), (9.0, 9.0), "start"),
        ((1.0, 1.0), (9.0, 11.0), "goal"),
        ((1.0, np.nan), (9.0, 9.0), "start"),
    ],
)
def test_bad_start_goal(space, start, goal, match):
    with pytest.raises(ValueError, match=match):
        RRTX(SPACES[space], start, goal, [Disc((5.0, 5.0), 1.0)])


def test_bad_arguments():
    sp = SPACES["plane"]
    with pytest.raises(ValueError, match="epsilon"):
        RRTX(sp, (1, 1), (9, 9), epsilon=-1.0)
    for bad in (-0.5, np.nan):
        with pytest.raises(ValueError, match="rebuild_fraction"):
            RRTX(sp, (1, 1), (9, 9), rebuild_fraction=bad)
    with pytest.raises(ValueError, match="obstacles"):
        RRTX(sp, (1, 1), (9, 9), obstacles=[(1, 2)])
    p = RRTX(sp, (1, 1), (9, 9))
    with pytest.raises(ValueError, match="poses"):
        p.set_humans(np.array([[1.0, np.inf, 0.0]]))
    with pytest.raises(ValueError, match="shape"):
        p.set_humans(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="n"):
        p.grow(-1)
    with pytest.raises(ValueError, match="remove"):
        p.update_obstacles(remove=[Disc((2, 2), 0.1)])
    with pytest.raises(ValueError, match="dt"):
        p.move_robot(-0.1)
    with pytest.raises(ValueError, match="^goal .* farther from the robot .* v_max \\* horizon"):
        RRTX(SpaceTime(BOUNDS, horizon=2.0), (1, 1), (9, 9))


def test_unreachable_goal_waits_without_crashing():
    wall = Polygon([(0.0, 5.0), (10.0, 5.0), (10.0, 5.5), (0.0, 5.5)])
    for sp in SPACES.values():
        p = RRTX(sp, (1, 1), (9, 9), [wall], epsilon=0.0, seed=0)
        p.grow(200)
        p.reduce()
        assert p.path().shape == (0, sp.dim)
        x = p.robot_state.copy()
        p.move_robot(0.5)
        np.testing.assert_array_equal(p.robot_state[:2], x[:2])
        check_invariants(p, drained=True)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    spacetime=st.booleans(),
    rebuild=st.sampled_from([0.0, 0.1, np.inf]),
    ops=st.lists(st.sampled_from(["add", "remove", "humans", "move", "grow"]), max_size=6),
)
def test_random_scenes(seed, spacetime, rebuild, ops):
    rng = np.random.default_rng(seed)
    sp = SPACES["spacetime" if spacetime else "plane"]
    obstacles = [Disc(rng.uniform(3, 7, 2), rng.uniform(0.2, 1.0)) for _ in range(2)]
    p = RRTX(
        sp,
        (1, 1),
        (9, 9),
        obstacles,
        cost=RadialDangerCost(),
        epsilon=0.0,
        seed=seed,
        rebuild_fraction=rebuild,
    )
    p.grow(150)
    extra = []
    for op in ops:
        if op == "add":
            ob = Disc(rng.uniform(1, 9, 2), rng.uniform(0.2, 1.0))
            extra.append(ob)
            p.update_obstacles(add=[ob])
        elif op == "remove" and extra:
            p.update_obstacles(remove=[extra.pop(0)])
        elif op == "humans":
            k = int(rng.integers(0, 4))
            p.set_humans(np.c_[rng.uniform(0, 10, (k, 2)), rng.uniform(-3, 3, k)])
        elif op == "move":
            p.move_robot(float(rng.uniform(0, 1)))
        elif op == "grow":
            p.grow(20)
        check_invariants(p)
    assert_optimal(p)


def _corruptions():
    # White-box: each breaks one invariant in the planner's private graph (p._graph).
    def cost(p):
        G = p._graph
        e = int(np.flatnonzero(G.alive[: G.m] & np.isfinite(G.cost[: G.m]))[5])
        G.cost[e] *= 1.01

    def parent(p):
        G = p._graph
        v = int(np.flatnonzero(G.parent[: G.n] >= 0)[3])
        G.children[G.parent[v]].discard(v)

    def lmc(p):
        G = p._graph
        v = int(np.flatnonzero(G.parent[: G.n] >= 0)[7])
        G.lmc[v] -= 1.0

    def queue(p):
        G = p._graph
        G.in_queue[int(np.flatnonzero(~G.in_queue[: G.n])[2])] = True

    def neighbours(p):
        G = p._graph
        e = int(np.flatnonzero(G.original[: G.m])[4])
        G.alive[e] = False

    return {"cost": cost, "parent": parent, "lmc": lmc, "queue": queue, "neighbours": neighbours}


@pytest.mark.parametrize("kind", ["cost", "parent", "lmc", "queue", "neighbours"])
def test_check_invariants_catches_corruption(kind):
    p = make(SPACES["plane"], RadialDangerCost(), seed=1, n=150)
    p.set_humans(np.array([[5.0, 2.0, 0.5]]))
    p.reduce(drain=True)
    check_invariants(p, drained=True)
    _corruptions()[kind](p)
    with pytest.raises(AssertionError):
        check_invariants(p, drained=True)


@pytest.mark.parametrize("space", SPACES)
def test_propagate_descendants(space):
    """Invariant 6: after orphaning a node, its whole former subtree has g = lmc = inf and no
    parent, V_c is empty, and the subtree's out-neighbours and parents are queued with g = inf."""
    p = make(SPACES[space], seed=2, n=300)
    p.reduce(drain=True)
    G = p._graph  # white-box: the children sets, N+ and V_c are the planner's private state
    kids = np.flatnonzero(G.parent[: G.n] >= 0)
    sizes = []
    for v in kids[:50]:
        stack, sub = [int(v)], set()
        while stack:
            u = stack.pop()
            sub.add(u)
            stack += list(G.children[u])
        sizes.append((len(sub), int(v), sub))
    _, v, sub = max(sizes)
    assert len(sub) > 3
    nbrs = set()
    for u in sub:
        nbrs |= set(G.head[G.n_plus(u)].tolist())
        nbrs.add(int(G.parent[u]))
    nbrs -= sub
    p.verify_orphan(v)
    p.propagate_descendants()
    assert not p._Vc and not G.orphan[: G.n].any()
    for u in sub:
        assert G.g[u] == np.inf and G.lmc[u] == np.inf and G.parent[u] == -1
        assert not G.children[u] and not G.in_queue[u]
    for u in nbrs:
        assert G.in_queue[u] and G.g[u] == np.inf
    assert_optimal(p)  # and the queue repairs it all


def test_batched_pedestrian_hits_equal_the_obstacle_test():
    """``human_hit_edges`` (the edge-pedestrian pairs whose boxes overlap, in one batch) flags
    exactly the live edges that ``segments_in_collision`` finds against the rectangles."""
    p = make(SPACES["spacetime"], seed=8, n=400)
    G = p._graph
    rng = np.random.default_rng(2)
    for k in range(10):
        poses = np.c_[rng.uniform(0, 10, (k % 5 + 1, 2)), rng.uniform(-3, 3, k % 5 + 1)]
        p.set_humans(poses)
        humans = [HumanRect(q) for q in poses]
        live = G.live_edges()
        a, b = G.segments(live)
        want = live[segments_in_collision(a, b, humans, p.robot_radius)]
        assert want.size > 0
        np.testing.assert_array_equal(human_hit_edges(G, humans, p.robot_radius), want)
        # and those are the edges the planner holds blocked by pedestrians
        np.testing.assert_array_equal(live[G.human_hit[live]], want)
