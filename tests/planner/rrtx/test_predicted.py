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
