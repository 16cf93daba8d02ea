"""The receding horizon of space-time RRTX (method §8): retirement into the past with reused
storage, goals on the fly, and the time convention.

After every retirement the invariants hold (``check_invariants``, which also checks that
reused storage is clean) and, after a drain with epsilon = 0, every ``lmc`` equals an
independent heap Dijkstra from the root (``dijkstra`` of ``test_rrtx``), in both propagation
modes (node by node, and one Dijkstra rebuild per cost batch).
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner import RRTX, Disc, Euclidean2D, Polygon, RadialDangerCost, SpaceTime
from planner.rrtx.invariants import check_invariants
from planner.rrtx.invariants import check_optimal as assert_optimal

BOUNDS = ((0.0, 10.0), (0.0, 10.0))
MODES = {"propagate": np.inf, "rebuild": 0.0}


def walkers(t: float) -> np.ndarray:
    """Two people walking across the box and back (x, y, heading)."""
    s = (1.0 * t) % 12.0
    s = s if s <= 6.0 else 12.0 - s
    back = (1.0 * t) % 12.0 > 6.0
    return np.array(
        [
            [2.0 + s, 7.0, np.pi if back else 0.0],
            [6.0, 1.5 + s, -np.pi / 2 if back else np.pi / 2],
        ]
    )


def make(horizon=6.0, seed=0, n=300, cost="radial", rebuild=0.1, epsilon=0.0, **kw):
    p = RRTX(
        SpaceTime(BOUNDS, horizon=horizon),
        (1.0, 1.0),
        (9.0, 9.0),
        [Disc((5.0, 5.0), 1.0)],
        cost=RadialDangerCost() if cost == "radial" else None,
        epsilon=epsilon,
        seed=seed,
        rebuild_fraction=rebuild,
        **kw,
    )
    p.grow(n)
    return p


def tick(p: RRTX, dt: float = 0.1, samples: int = 5) -> int:
    """One replanning tick on the robot's clock: move, recede, see the people, grow (the
    tick's samples in one batch, as the navigator grows them), reduce."""
    p.move_robot(dt)
    retired = p.recede()
    t = float(p.robot_state[2])
    p.set_humans(walkers(t), time=t)
    p.grow(samples, min_batch=2)
    p.reduce()
    return retired


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("cost", ["length", "radial"])
def test_retirement_keeps_the_invariants_and_the_oracle(mode, cost):
    p = make(cost=cost, rebuild=MODES[mode], seed=3)
    assert_optimal(p)
    retired = 0
    for k in range(120):
        retired += tick(p)
        check_invariants(p)
        if k % 15 == 0:
            assert_optimal(p)
        t = p.robot_state[2]
        s = p.snapshot()
        times = s["states"][s["node_alive"], 2]
        assert times.min() >= t - p.retire_margin - 1e-12  # nothing older is kept
        if k == 60:
            p.set_goal((9.0, 1.0))  # and on to a new goal, mid-run
            check_invariants(p, drained=True)
            assert_optimal(p)
    assert retired > 0 and p.n_retired == retired
    assert_optimal(p)
    if mode == "propagate":
        assert p.n_rebuilds == 1  # set_goal's only
    np.testing.assert_allclose(p.robot_state[:2], [9.0, 1.0], atol=1e-9)  # it got there


def test_the_time_convention():
    """States carry the time on the planner's clock: the robot's time runs with its clock,
    time increases along every parent edge up to the goal copies, and the plan is timed."""
    # one sample at a time: in this 6 s window for a 5.7 s crossing the start joins the
    # graph within 300 samples for some seeds only, seed 0's draws one by one among them
    p = make(cost="length", t_start=100.0, grow_batch=1)
    assert p.robot_state[2] == 100.0
    s = p.snapshot()
    alive, par, X = s["node_alive"], s["parent"], s["states"]
    kids = np.flatnonzero(alive & (par >= 0))
    assert np.all(X[par[kids], 2] > X[kids, 2])
    copies = s["goal_nodes"][1:]
    assert np.all(np.isin(X[copies, 2] / p.wait_step, np.arange(0, 200)))  # on a grid
    assert X[copies, 2].max() <= 100.0 + p.space.horizon
    plan = p.path()
    assert plan[0, 2] == 100.0 and np.all(np.diff(plan[:, 2]) > 0)
    np.testing.assert_array_equal(plan[-1, :2], [9.0, 9.0])  # arrives at a goal copy
    assert np.isfinite(plan).all()
    for _ in range(7):
        p.move_robot(0.1)
    assert p.robot_state[2] == pytest.approx(100.7)
    np.testing.assert_allclose(
        p.robot_state[:2], [np.interp(100.7, plan[:, 2], plan[:, i]) for i in (0, 1)]
    )


def test_storage_is_bounded_and_reused():
    """A long run over a short window, nodes refilled to a target each tick: the node and
    edge arrays stop growing once the first window has passed, and the ids are reused."""
    p = make(horizon=10.0, cost="length", n=0)
    while p.n < 300:
        p.grow(50)
    G = p._graph  # white-box: the storage high-water marks
    target = p.n
    marks = []
    goals = [(9.0, 1.0), (1.0, 9.0), (9.0, 9.0), (1.0, 1.0)]
    for k in range(600):
        p.move_robot(0.1)
        p.recede()
        p.grow(max(5, target - p.n))
        p.reduce()
        if np.hypot(*(p.robot_state[:2] - p.goal)) < 1e-9:
            p.set_goal(goals[k % 4])
        marks.append((G.n, G.m, G.states.shape[0], G.tail.shape[0], p.n))
    marks = np.array(marks)
    first, rest = marks[:100], marks[100:]
    assert rest[:, 0].max() <= 1.2 * first[:, 0].max()  # node ids in use
    assert rest[:, 1].max() <= 1.3 * first[:, 1].max()  # edge ids in use
    assert rest[-1, 2] == marks[150, 2] and rest[-1, 3] == marks[150, 3]  # no reallocation
    assert p.n_retired > 3 * G.n  # many times the storage passed through it
    check_invariants(p)
    assert_optimal(p)


def test_set_goal_refuses_a_bad_goal_and_keeps_the_planner():
    p = make(n=250)
    p.reduce(drain=True)
    before = p.snapshot()
    for bad, match in (
        ((5.0, 5.0), r"^goal \(5.0, 5.0\) is inside an obstacle"),
        ((12.0, 1.0), r"^goal \(12.0, 1.0\) is outside the bounds"),
        ((np.nan, 1.0), r"^goal must be two finite numbers"),
    ):
        with pytest.raises(ValueError, match=match):
            p.set_goal(bad)
        after = p.snapshot()
        for key in ("states", "lmc", "g", "parent", "edges", "edge_cost", "goal_nodes"):
            np.testing.assert_array_equal(after[key], before[key])
    far = RRTX(SpaceTime(BOUNDS, horizon=3.0), (1.0, 1.0), (6.0, 1.0), seed=0)
    with pytest.raises(ValueError, match=r"^goal \(9.0, 9.0\) is farther from the robot"):
        far.set_goal((9.0, 9.0))


@pytest.mark.parametrize("mode", MODES)
def test_set_goal_in_the_plane(mode):
    p = RRTX(
        Euclidean2D(BOUNDS),
        (1.0, 1.0),
        (9.0, 9.0),
        [Disc((5.0, 5.0), 1.0)],
        cost=RadialDangerCost(),
        epsilon=0.0,
        seed=2,
        rebuild_fraction=MODES[mode],
    )
    p.grow(300)
    p.set_humans(walkers(0.0))
    p.move_robot(1.0)
    p.set_goal((9.0, 1.0))
    check_invariants(p, drained=True)
    assert_optimal(p)
    for _ in range(100):
        p.move_robot(0.1)
    np.testing.assert_allclose(p.robot_state, [9.0, 1.0], atol=1e-9)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    rebuild=st.sampled_from([0.0, 0.1, np.inf]),
    ops=st.lists(
        st.sampled_from(["tick", "tick", "obstacle", "goal", "place", "wait"]),
        min_size=3,
        max_size=12,
    ),
)
def test_random_receding_scenes(seed, rebuild, ops):
    rng = np.random.default_rng(seed)
    p = make(horizon=8.0, seed=seed, n=200, rebuild=rebuild)
    extra = []
    for op in ops:
        if op == "tick":
            tick(p, dt=float(rng.uniform(0.05, 0.8)))
        elif op == "obstacle":
            if extra and rng.random() < 0.5:
                p.update_obstacles(remove=[extra.pop()])
            else:
                ob = Polygon(rng.uniform(2, 8, 2) + np.array([[0, 0], [1, 0], [1, 0.3]]))
                extra.append(ob)
                p.update_obstacles(add=[ob])
        elif op == "goal":
            g = rng.uniform(0.5, 9.5, 2)
            try:
                p.set_goal(g)
            except ValueError:
                pass  # in an obstacle or out of reach: refused, the planner as it was
        elif op == "place":
            # the robot found elsewhere (it executed an older plan)
            xy = np.clip(p.robot_state[:2] + rng.normal(0, 0.3, 2), 0.5, 9.5)
            if not any(o.contains(xy[None], p.robot_radius)[0] for o in p._obstacles):
                p.place_robot(xy, float(p.robot_state[2]) + 0.1)
                p.recede()
        elif op == "wait":
            p.move_robot(float(rng.uniform(0, 3)))
            p.recede()
        check_invariants(p)
    assert_optimal(p)
