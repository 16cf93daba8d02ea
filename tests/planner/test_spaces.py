"""State spaces: lengths and feasible moves against method §8's formulas written out by hand."""

import math

import numpy as np
import pytest

from planner import Euclidean2D, SpaceTime

B = ((-3.0, 4.0), (-10.0, 4.0))


def test_plane_distance_is_euclidean_and_every_move_is_feasible():
    sp = Euclidean2D(B)
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    want = [math.hypot(*(q - p)) for p, q in zip(a, b)]
    np.testing.assert_allclose(sp.distance(a, b), want, rtol=1e-14)
    assert sp.valid_move(a, b).all()


def test_spacetime_length_and_speed_limit_by_hand():
    sp = SpaceTime(B, horizon=30.0, v_max=2.0, c_t=1.0)
    v = np.array([0.0, 0.0, 5.0])
    # 3-4-5 in space, 2.5 s later on the clock: d = sqrt(25 + 2.5^2).
    u = np.array([3.0, 4.0, 7.5])
    assert sp.distance(v, u) == pytest.approx(math.sqrt(25 + 2.5**2), rel=1e-14)
    assert bool(sp.valid_move(v, u))  # 5 m in 2.5 s = 2 m/s, on the limit
    assert not bool(sp.valid_move(v, np.array([3.0, 4.0, 7.4])))  # too fast
    assert not bool(sp.valid_move(u, v))  # time must increase toward the goal
    assert not bool(sp.valid_move(v, v))  # no zero-duration move
    assert bool(sp.valid_move(v, np.array([0.0, 0.0, 9.0])))  # waiting is a move


def test_spacetime_sampling_interval_is_feasible():
    """Every sample lies on some feasible path robot -> sample -> the goal by the window's
    end (Otte's rule), and the times fill that interval uniformly."""
    sp = SpaceTime(B, horizon=30.0)
    rng = np.random.default_rng(1)
    robot, end = np.array([-2.0, -9.0, 100.0]), np.array([3.0, 3.0, 130.0])
    got, frac = 0, []
    for _ in range(2000):
        x = sp.sample(rng, robot, end)
        if x is None:
            continue
        got += 1
        assert bool(sp.in_bounds(x))
        assert bool(sp.valid_move(robot, x)) and bool(sp.valid_move(x, end))
        lo = robot[2] + np.linalg.norm(x[:2] - robot[:2]) / sp.v_max
        hi = end[2] - np.linalg.norm(x[:2] - end[:2]) / sp.v_max
        frac.append((x[2] - lo) / (hi - lo))
    assert got > 1200
    # uniform on [0, 1]: Kolmogorov-Smirnov against the uniform CDF
    from scipy.stats import kstest

    assert kstest(frac, "uniform").pvalue > 1e-3


def test_steer_saturates_to_delta_on_the_segment():
    for sp in (Euclidean2D(B), SpaceTime(B)):
        u = np.zeros(sp.dim)
        v = np.full(sp.dim, 3.0)
        s = sp.steer(v, u, 1.0)
        assert sp.distance(s, u) == pytest.approx(1.0, rel=1e-12)
        # Collinear with u and v.
        e = sp.embed(s) - sp.embed(u)
        f = sp.embed(v) - sp.embed(u)
        assert np.linalg.norm(np.cross(np.r_[e, 0][:3], np.r_[f, 0][:3])) < 1e-12


@pytest.mark.parametrize(
    "kw",
    [
        {"bounds": ((0, 0), (0, 1))},
        {"bounds": ((0, 1),)},
        {"bounds": ((0, np.nan), (0, 1))},
        {"bounds": ((0, 1), (0, 1)), "v_max": 0.0},
    ],
)
def test_bad_space_arguments(kw):
    with pytest.raises(ValueError, match="bounds|v_max"):
        Euclidean2D(**kw)


def test_bad_spacetime_arguments():
    with pytest.raises(ValueError, match="^horizon must be > 0"):
        SpaceTime(B, horizon=-1.0)
    with pytest.raises(ValueError, match="^horizon must be > 0"):
        SpaceTime(B, t_max=0.0)  # the former name
    assert SpaceTime(B, t_max=12.0).horizon == SpaceTime(B, 12.0).t_max == 12.0
    with pytest.raises(ValueError, match="c_t"):
        SpaceTime(B, c_t=0.0)
