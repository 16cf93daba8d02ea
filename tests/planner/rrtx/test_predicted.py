"""Constant-velocity space-time blocking (planner.rrtx.predicted) against brute-force sampling."""

from __future__ import annotations

import numpy as np

from planner.obstacles import HumanRect
from planner.rrtx.predicted import moving_pair_hits, swept_circle
from planner.sim.metrics import rectangle_surface_distance


def _brute(a, b, ta, tb, pose, v, horizon, margin, n=4001):
    """Dense samples of the robot along its segment against the moving rectangle."""
    tau = np.linspace(max(ta, 0.0), min(tb, horizon), n)
    if tau[0] > tau[-1]:
        return np.inf
    s = (tau - ta) / (tb - ta) if tb > ta else np.zeros_like(tau)
    robot = a + s[:, None] * (b - a)
    moved = np.concatenate([pose[:2] + v * tau[:, None], np.full((n, 1), pose[2])], axis=1)
    return float(rectangle_surface_distance(robot, moved, robot_radius=margin).min())


def test_exact_test_agrees_with_dense_sampling():
    rng = np.random.default_rng(11)
    horizon, margin = 3.0, 0.2
    agree = hits = 0
    for _ in range(3000):
        pose = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi)])
        v = rng.uniform(-1.5, 1.5, 2)
        a, b = rng.uniform(-4, 4, (2, 2))
        ta = rng.uniform(-2, 4)
        tb = ta + rng.uniform(0.1, 3.0)
        exact = moving_pair_hits(
            a[None], b[None], [ta], [tb], [0], [HumanRect(pose)], v[None], horizon, margin
        )[0]
        d = _brute(a, b, ta, tb, pose, v, horizon, margin)
        # away from grazing contacts (within the sampling step) the two must agree
        if abs(d) > 2e-3 * (1 + np.linalg.norm(b - a) + np.linalg.norm(v) * 3):
            assert exact == (d <= 0.0), (pose, v, a, b, ta, tb, d)
            agree += 1
            hits += exact
    assert agree > 2500 and 100 < hits < agree - 100  # both outcomes well represented


def test_nothing_outside_the_horizon_and_before_the_observation():
    h = [HumanRect((0.0, 0.0, 0.0))]
    v = np.array([[1.0, 0.0]])
    # the robot crosses the person's line at x = 4 at tau = 4 s: the person is there at 4 s,
    # but their prediction ends at 3 s
    a, b = np.array([[4.0, -2.0]]), np.array([[4.0, 2.0]])
    assert not moving_pair_hits(a, b, [3.0], [5.0], [0], h, v, 3.0, 0.2)[0]
    assert moving_pair_hits(a, b, [3.0], [5.0], [0], h, v, 5.0, 0.2)[0]
    # standing at the person's observed spot before the observation: no hit
    assert not moving_pair_hits(
        np.zeros((1, 2)), np.zeros((1, 2)), [-2.0], [-1.0], [0], h, v, 3.0, 0.2
    )[0]
    # the static test would block this edge for all times; crossing behind a walker is free
    a, b = np.array([[0.0, -2.0]]), np.array([[0.0, 2.0]])
    assert not moving_pair_hits(a, b, [1.0], [2.0], [0], h, v, 3.0, 0.2)[0]
    assert moving_pair_hits(a, b, [-1.0], [1.0], [0], h, v, 3.0, 0.2)[0]


def test_swept_circle_holds_the_moving_rectangle():
    rng = np.random.default_rng(2)
    for _ in range(200):
        pose = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi)])
        v = rng.uniform(-2, 2, 2)
        h = HumanRect(pose)
        c, r = swept_circle(h, v, 3.0)
        for tau in np.linspace(0, 3, 7):
            corners = h.vertices + v * tau
            assert np.all(np.linalg.norm(corners - c, axis=1) <= r + 1e-9)


def test_rrtx_in_predicted_mode_keeps_its_invariants():
    from planner.rrtx import RRTX
    from planner.rrtx.invariants import check_invariants
    from planner.spaces import SpaceTime

    space = SpaceTime(((-5.0, 5.0), (-5.0, 5.0)), horizon=8.0)
    p = RRTX(space, start=(-4.0, 0.0), goal=(4.0, 0.0), seed=3, epsilon=0.0, predict_humans=3.0)
    p.grow(400)
    walkers = np.array([[-2.5, -2.0, np.pi / 2], [-1.0, 2.5, -np.pi / 2]])
    vel = np.array([[0.0, 1.2], [0.0, -1.0]])
    retired = 0
    for k in range(6):
        p.set_humans(walkers + np.c_[vel * 0.1 * k, np.zeros(2)], time=0.1 * k, velocities=vel)
        p.reduce(drain=True)
        check_invariants(p, drained=True)
        snap = p.snapshot()
        states, edges = snap["states"], snap["edges"]
        a, b = states[edges[:, 0]], states[edges[:, 1]]
        # brute force: every live edge against every walker, straight from the definition
        humans = [HumanRect(w + np.r_[v * 0.1 * k, 0.0]) for w, v in zip(walkers, vel)]
        t_obs = p.robot_state[2]
        hit = np.zeros(len(edges), bool)
        for j in range(2):
            hit |= moving_pair_hits(
                a[:, :2],
                b[:, :2],
                a[:, 2] - t_obs,
                b[:, 2] - t_obs,
                np.full(len(edges), j),
                humans,
                vel,
                3.0,
                p.robot_radius,
            )
        assert np.array_equal(np.isinf(snap["edge_cost"]), hit)
        assert hit.any() and not hit.all()
        p.move_robot(0.6)
        retired += p.recede()  # the window moves on: the past is retired in this mode too
    assert retired > 0


def test_predicted_mode_needs_space_time_and_a_horizon():
    import pytest

    from planner.rrtx import RRTX
    from planner.spaces import Euclidean2D, SpaceTime

    with pytest.raises(ValueError, match="predict_humans needs a SpaceTime"):
        RRTX(Euclidean2D(((0, 1), (0, 1))), start=(0.1, 0.1), goal=(0.9, 0.9), predict_humans=3.0)
    with pytest.raises(ValueError, match="predict_humans must be > 0"):
        RRTX(SpaceTime(((0, 1), (0, 1))), start=(0.1, 0.1), goal=(0.9, 0.9), predict_humans=0.0)
    p = RRTX(SpaceTime(((0, 1), (0, 1))), start=(0.1, 0.1), goal=(0.9, 0.9), predict_humans=3.0)
    with pytest.raises(ValueError, match="velocities must be finite"):
        p.set_humans(np.zeros((1, 3)), velocities=np.zeros((2, 2)))
