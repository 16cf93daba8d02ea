"""Informed sampling (Gammell, Srinivasa & Barfoot 2014) of ``RRTX(informed=True)``.

The references are mathematical: a point ``x`` is in the informed set iff ``|x - a| + |x - b|
<= c_best`` (foci ``a``, ``b``); a uniform point of an ellipse maps, in the frame of its
axes scaled to the unit circle, to a point whose squared radius and angle are independent and
uniform on ``[0, 1)`` and ``[0, 2 pi)``; on a clipped ellipse the reference is naive rejection
of uniform points of the bounds; the share of uniform samples is binomial.
"""

import copy
import math

import numpy as np
import pytest
from scipy import stats

from planner import RRTX, Disc, Euclidean2D, Polygon, RadialDangerCost, SpaceTime
from planner.app.bench import race_problems, visibility_optimum
from planner.rrtx.invariants import check_optimal

BOUNDS = ((0.0, 10.0), (0.0, 10.0))


def _inside(X, a, b, c_best):
    return np.linalg.norm(X - a, axis=1) + np.linalg.norm(X - b, axis=1) <= c_best * (1 + 1e-12)


def _unit_frame(X, a, b, c_best):
    """Points ``X (k, 2)`` in the ellipse's axes, each scaled by its semi-axis: ``(k, 2)``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    c_min = np.linalg.norm(b - a)
    e1 = (b - a) / c_min
    e2 = np.array([-e1[1], e1[0]])
    d = X - 0.5 * (a + b)
    return np.c_[d @ e1 / (0.5 * c_best), d @ e2 / (0.5 * math.sqrt(c_best**2 - c_min**2))]


@pytest.mark.parametrize(
    "a, b, c_best",
    [
        ((3.0, 4.0), (7.0, 6.5), 5.2),  # inside the bounds: drawn from the disc
        ((0.5, 0.5), (9.0, 2.0), 9.5),  # clipped by the bounds: drawn from the disc, redrawn
        ((1.0, 5.0), (9.0, 5.0), 30.0),  # larger than the bounds: drawn from the bounds
    ],
)
def test_informed_samples_lie_in_the_ellipse_and_the_bounds(a, b, c_best):
    sp = Euclidean2D(BOUNDS)
    X = sp.informed_many(np.random.default_rng(1), 5000, a, b, c_best)
    assert X.shape == (5000, 2)
    assert np.all(sp.in_bounds(X))
    assert np.all(_inside(X, np.array(a), np.array(b), c_best))


def test_informed_samples_are_uniform_in_the_ellipse():
    """Squared radius and angle in the unit-circle frame: each KS-uniform, and jointly
    uniform on a 5 x 8 grid of cells of equal area (chi-square: independence too)."""
    a, b, c_best = np.array([2.5, 3.0]), np.array([6.0, 7.5]), 6.4  # inside the bounds
    X = Euclidean2D(BOUNDS).informed_many(np.random.default_rng(7), 20_000, a, b, c_best)
    Z = _unit_frame(X, a, b, c_best)
    r2 = np.sum(Z * Z, axis=1)
    phi = np.mod(np.arctan2(Z[:, 1], Z[:, 0]), 2 * math.pi)
    assert r2.max() <= 1 + 1e-12
    assert stats.kstest(r2, "uniform").pvalue > 1e-3
    assert stats.kstest(phi, "uniform", args=(0.0, 2 * math.pi)).pvalue > 1e-3
    cells = np.floor(r2 * 5).astype(int) * 8 + np.floor(phi / (2 * math.pi) * 8).astype(int)
    counts = np.bincount(np.minimum(cells, 39), minlength=40)
    assert stats.chisquare(counts).pvalue > 1e-3


@pytest.mark.parametrize(
    "a, b, c_best",
    # drawn from the disc (the first two) and from the bounds (the ellipse is the larger)
    [((0.5, 0.5), (9.0, 2.0), 9.5), ((1.0, 5.0), (9.0, 5.0), 12.0), ((1.0, 5.0), (9.0, 5.0), 14.5)],
)
def test_informed_samples_on_a_clipped_ellipse_match_naive_rejection(a, b, c_best):
    """Uniform on the ellipse within the bounds: the same law, coordinate by coordinate
    (two-sample KS), as uniform points of the bounds kept when inside the ellipse."""
    a, b = np.array(a), np.array(b)
    sp = Euclidean2D(BOUNDS)
    X = sp.informed_many(np.random.default_rng(3), 8000, a, b, c_best)
    U = np.random.default_rng(4).uniform(0.0, 10.0, (200_000, 2))
    ref = U[_inside(U, a, b, c_best)][:8000]
    assert ref.shape[0] == 8000
    for j in range(2):
        assert stats.ks_2samp(X[:, j], ref[:, j]).pvalue > 1e-3


def _solved(informed_uniform=0.1, seed=0):
    """A planner on the empty square with a path from (3, 5) to (7, 5.5)."""
    p = RRTX(
        Euclidean2D(BOUNDS),
        (3.0, 5.0),
        (7.0, 5.5),
        seed=seed,
        informed=True,
        informed_uniform=informed_uniform,
    )
    while not np.isfinite(p.path_cost()):
        p.grow(50)
    return p


@pytest.mark.parametrize("u", [0.0, 0.1, 0.5, 1.0])
def test_the_uniform_share_is_binomial(u):
    """A sample falls outside the ellipse only when drawn uniformly, with probability
    ``u (1 - pi r1 r2 / area)`` (the ellipse lies inside the bounds): the count of such
    samples among ``k`` is binomial, batch and single draws alike."""
    p = _solved(u)
    a, b, c = p.snapshot()["states"][p.v_bot], p.goal, p.path_cost()
    c_min = float(np.linalg.norm(b - a))
    r1, r2 = c / 2, math.sqrt(c * c - c_min * c_min) / 2
    assert p.space.in_bounds(np.array([a, b])).all() and r1 < 2.5  # inside the square
    q = u * (1 - math.pi * r1 * r2 / 100.0)
    k = 20_000
    X, ok = p._sample_many(k)
    assert ok.all()
    single = np.array([p._sample()[0] for _ in range(4000)])
    for S in (X, single):
        out = int(np.sum(~_inside(S, a, b, c)))
        if q == 0.0:
            assert out == 0
        else:
            assert stats.binomtest(out, S.shape[0], q).pvalue > 1e-3


def _uniform_draws_equal(p, k=500):
    """Whether the planner's next ``k`` batch draws are the space's uniform ones."""
    twin = copy.deepcopy(p._rng)
    X, _ = p._sample_many(k)
    Y, _ = p.space.sample_many(twin, k, p.robot_state, p.goal)
    return np.array_equal(X, Y)


def test_before_a_solution_sampling_is_the_uniform_one():
    """No path yet, or the path blocked: the informed planner draws exactly the uniform
    samples (same stream), and grows the same graph as the plain one."""
    wall = Polygon([(4.8, -1.0), (5.2, -1.0), (5.2, 11.0), (4.8, 11.0)])
    kw = dict(seed=5)
    p = RRTX(Euclidean2D(BOUNDS), (1.0, 5.0), (9.0, 5.0), [wall], informed=True, **kw)
    q = RRTX(Euclidean2D(BOUNDS), (1.0, 5.0), (9.0, 5.0), [wall], **kw)
    p.grow(600)
    q.grow(600)
    assert not np.isfinite(p.path_cost())  # the wall leaves the start no path
    sp, sq = p.snapshot(), q.snapshot()
    assert np.array_equal(sp["states"], sq["states"])
    assert np.array_equal(sp["edges"], sq["edges"])
    assert _uniform_draws_equal(p)
    # a path, then an obstacle that blocks every path: uniform again
    r = _solved()
    assert not _uniform_draws_equal(r)
    r.update_obstacles(add=[wall])
    assert not np.isfinite(r.path_cost())  # the robot has no target: it waits
    assert _uniform_draws_equal(r)


def test_informed_rrtx_reaches_near_optimal_in_fewer_samples():
    """The disc race map (length cost): samples to a path within 1 % of the visibility-graph
    optimum, median of five seeds, with and without informed sampling."""
    bounds, obstacles, start, goal = race_problems()["disc"]
    target = 1.01 * visibility_optimum(start, goal, obstacles)
    med = {}
    for informed in (False, True):
        n = []
        for seed in range(5):
            p = RRTX(
                Euclidean2D(bounds),
                start,
                goal,
                obstacles,
                epsilon=0.0,
                seed=seed,
                informed=informed,
            )
            while p.path_cost() > target and p.n_samples < 5000:
                p.grow(25)
            assert p.path_cost() <= target
            n.append(p.n_samples)
        med[informed] = float(np.median(n))
    assert med[True] < med[False]


def test_bad_informed_arguments():
    st = SpaceTime(BOUNDS, horizon=30.0)
    with pytest.raises(ValueError, match="informed=True needs a planar"):
        RRTX(st, (1.0, 1.0), (9.0, 9.0), informed=True)
    sp = Euclidean2D(BOUNDS)
    for u in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="informed_uniform must be in"):
            RRTX(sp, (1.0, 1.0), (9.0, 9.0), informed=True, informed_uniform=u)
    with pytest.raises(ValueError, match="informed must be True or False"):
        RRTX(sp, (1.0, 1.0), (9.0, 9.0), informed="yes")
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="c_best must be finite"):
        sp.informed_many(rng, 10, (1.0, 1.0), (4.0, 5.0), 4.9)
    with pytest.raises(ValueError, match="c_best must be finite"):
        sp.informed_many(rng, 10, (1.0, 1.0), (4.0, 5.0), float("inf"))
    with pytest.raises(ValueError, match="foci must lie inside"):
        sp.informed_many(rng, 10, (-1.0, 1.0), (4.0, 5.0), 7.0)
    with pytest.raises(ValueError, match="informed sampling is planar"):
        st.informed_many(rng, 10, (1.0, 1.0), (4.0, 5.0), 7.0)
    # at c_best = c_min the ellipse is the segment between the foci (1, 1) and (4, 5)
    X = sp.informed_many(rng, 100, (1.0, 1.0), (4.0, 5.0), 5.0)
    v = X - 1.0
    assert np.allclose(v[:, 0] * 4.0 - v[:, 1] * 3.0, 0.0, atol=1e-9)  # on the line
    assert np.all((v @ np.array([0.6, 0.8]) >= -1e-9) & (v @ np.array([0.6, 0.8]) <= 5 + 1e-9))


def test_informed_replanning_keeps_the_tree_optimal_and_follows_the_robot():
    """Informed sampling changes only where samples go: while obstacles appear, people walk
    (a danger cost, PDI >= 0) and the robot moves, the tree stays the shortest-path tree of
    its graph (heap Dijkstra oracle), and with no uniform share every draw lies in the
    ellipse of the robot's current node, the goal and its current cost-to-goal."""
    p = RRTX(
        Euclidean2D(BOUNDS),
        (1.0, 2.0),
        (9.0, 8.0),
        cost=RadialDangerCost(),
        epsilon=0.0,
        seed=2,
        informed=True,
        informed_uniform=0.0,
    )
    p.grow(400)
    humans = np.array([[4.0, 4.0, 0.3], [6.0, 6.5, -2.5]])
    for it in range(3):
        p.update_obstacles(add=[Disc((3.0 + 1.5 * it, 4.0 + it), 0.4)])
        humans[:, :2] += 0.3 * np.c_[np.cos(humans[:, 2]), np.sin(humans[:, 2])]
        p.set_humans(humans, time=0.1 * it)
        p.move_robot(0.5)
        p.grow(100)
        check_optimal(p)
        assert np.isfinite(p.path_cost())
        a, c = p.snapshot()["states"][p.v_bot], p.path_cost()
        X, _ = p._sample_many(2000)
        assert np.all(_inside(X, a, p.goal, c)) and np.all(p.space.in_bounds(X))
