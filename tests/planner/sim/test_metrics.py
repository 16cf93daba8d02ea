"""Metrics of method §10 on hand-made trajectories whose answers are worked out by hand."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.constants import HUMAN_DEPTH, HUMAN_WIDTH
from planner.sim import metrics as m

DT = 0.1


def straight(speed=1.0, duration=5.0):
    t = np.arange(0.0, duration + DT / 2, DT)
    xy = np.stack([speed * t, np.zeros_like(t)], axis=1)
    return t, xy


def test_straight_line():
    t, xy = straight(speed=1.0, duration=5.0)
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0))
    assert out["success"] is True
    assert out["time_to_goal"] == pytest.approx(4.8)  # first sample within 0.2 m of the goal
    assert out["path_length"] == pytest.approx(5.0, rel=1e-12)
    assert out["path_length_ratio"] == pytest.approx(1.0, rel=1e-12)
    assert out["heading_change"] == pytest.approx(0.0, abs=1e-12)
    assert out["path_irregularity"] == pytest.approx(0.0, abs=1e-12)
    assert out["jerk"] == pytest.approx(0.0, abs=1e-9)
    assert out["time_not_moving"] == 0.0
    assert out["min_clearance_center"] is None  # no pedestrian: no clearance, not a made-up number
    assert out["collisions"] == 0
    assert set(out) == set(m.METRIC_NAMES) | set(m.BENCHMARK_METRIC_NAMES)


def test_circle_heading_change_and_irregularity():
    # N chords of a circle of radius R: each turn is 2 pi / N, N - 1 turns, length 2 N R sin(pi/N).
    n, radius = 40, 1.5
    phi = np.linspace(0.0, 2 * np.pi, n + 1)
    xy = radius * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    t = DT * np.arange(n + 1)
    turns = 2 * np.pi * (n - 1) / n
    chord_length = 2 * n * radius * np.sin(np.pi / n)
    assert m.heading_change(t, xy) == pytest.approx(turns, rel=1e-12)
    assert m.path_length(xy) == pytest.approx(chord_length, rel=1e-12)
    assert m.path_irregularity(t, xy) == pytest.approx(turns / chord_length, rel=1e-12)


def test_stop_counts_time_not_moving_but_not_near_goal():
    # 1 s at 1 m/s, 2 s standing, 1 s at 1 m/s, then 1 s standing at the goal.
    seg = [np.linspace(0, 1, 11), np.ones(20), np.linspace(1, 2, 11)[1:], 2 * np.ones(10)]
    x = np.concatenate(seg)
    t = DT * np.arange(x.size)
    xy = np.stack([x, np.zeros_like(x)], axis=1)
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(2, 0))
    # The stop holds the position from sample 10 to 30: intervals 10..29, i.e. 2.0 s; the wait at
    # the goal (within 0.2 m) is not counted.
    assert out["time_not_moving"] == pytest.approx(2.0, rel=1e-12)
    assert out["heading_change"] == pytest.approx(0.0, abs=1e-12)  # same direction after the stop
    assert out["path_length"] == pytest.approx(2.0, rel=1e-12)


def test_known_jerk():
    j = 3.0
    t = DT * np.arange(30)
    xy = np.stack([j * t**3 / 6, -2 * j * t**3 / 6], axis=1)
    assert m.mean_jerk(t, xy) == pytest.approx(j * math.sqrt(5), rel=1e-9)


def test_reversal_is_pi():
    x = np.concatenate([np.linspace(0, 1, 11), np.linspace(1, 0, 11)[1:]])
    t = DT * np.arange(x.size)
    xy = np.stack([x, np.zeros_like(x)], axis=1)
    assert m.heading_change(t, xy) == pytest.approx(np.pi, rel=1e-12)


def test_clearance_to_a_standing_pedestrian():
    # Pedestrian at (2.5, 1) facing +x: its rectangle spans 0.3 m along x and 0.5 m along y, so the
    # nearest point to the robot's line y = 0 is 1 - 0.25 = 0.75 m away; minus the 0.2 m disc.
    t, xy = straight(speed=1.0, duration=5.0)
    peds = np.broadcast_to(np.array([2.5, 1.0, 0.0]), (t.size, 1, 3))
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0), ped_pose=peds)
    assert out["min_clearance_center"] == pytest.approx(1.0, abs=1e-12)
    assert out["min_clearance_surface"] == pytest.approx(0.55, abs=1e-12)
    assert out["collisions"] == 0
    assert out["time_intimate"] == 0.0
    # Centre distance below 1.2 m where |x - 2.5| < sqrt(1.44 - 1) = 0.663 m: samples x = 1.9..3.1
    # (13 samples of 0.1 s).
    assert out["time_personal"] == pytest.approx(1.3, abs=1e-9)


def test_pedestrian_turned_sideways_changes_surface_distance():
    # Facing +y, the 0.3 m side faces the robot: 1 - 0.15 - 0.2 = 0.65 m.
    d = m.rectangle_surface_distance(np.array([0.0, 0.0]), np.array([0.0, 1.0, np.pi / 2]))
    assert d == pytest.approx(0.65, abs=1e-12)


def brute_rectangle_distance(point, pose, length=HUMAN_DEPTH, width=HUMAN_WIDTH):
    """Distance to a dense sampling of the rectangle's boundary, negative inside."""
    s = np.linspace(-0.5, 0.5, 2001)
    hl, hw = 0.5 * length, 0.5 * width
    edges = np.concatenate(
        [
            np.stack([s * length, -hw + 0 * s], 1),
            np.stack([s * length, hw + 0 * s], 1),
            np.stack([-hl + 0 * s, s * width], 1),
            np.stack([hl + 0 * s, s * width], 1),
        ]
    )
    c, sn = np.cos(pose[2]), np.sin(pose[2])
    world = pose[:2] + edges @ np.array([[c, sn], [-sn, c]])
    d = np.min(np.linalg.norm(world - point, axis=1))
    local = np.array([[c, sn], [-sn, c]]) @ (point - pose[:2])
    inside = abs(local[0]) < hl and abs(local[1]) < hw
    return -d if inside else d


@settings(max_examples=60, deadline=None)
@given(
    px=st.floats(-2, 2),
    py=st.floats(-2, 2),
    hx=st.floats(-1, 1),
    hy=st.floats(-1, 1),
    th=st.floats(-4, 4),
)
def test_surface_distance_matches_brute_force(px, py, hx, hy, th):
    point, pose = np.array([px, py]), np.array([hx, hy, th])
    got = m.rectangle_surface_distance(point, pose, robot_radius=0.0)
    # The boundary sampling step is 0.25 mm; the distance to a sampled edge is off by at most half.
    assert got == pytest.approx(brute_rectangle_distance(point, pose), abs=2e-4)


def test_collision_onsets_and_intimate_zone():
    # The robot stands at the origin; a pedestrian walks through it along +y, then turns back and
    # walks through again: two contacts.
    y = np.concatenate([np.linspace(-2, 2, 41), np.linspace(2, -2, 41)[1:]])
    t = DT * np.arange(y.size)
    xy = np.zeros((t.size, 2))
    theta = np.where(np.arange(y.size) < 41, np.pi / 2, -np.pi / 2)
    peds = np.stack([np.zeros_like(y), y, theta], axis=1)[:, None, :]
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0), ped_pose=peds)
    assert out["collisions"] == 2
    assert out["min_clearance_surface"] < 0
    # Contact when |y| <= 0.15 + 0.2 = 0.35: y in {-0.3 .. 0.3} on each pass.
    assert out["success"] is False and out["time_to_goal"] is None
    # Intimate zone: |y| < 0.45 -> 9 samples a pass, 18 in all; the last sample has no interval.
    assert out["time_intimate"] == pytest.approx(1.8, abs=1e-9)
    # Standing far from the goal the whole time (the last sample ends the run).
    assert out["time_not_moving"] == pytest.approx(t[-1], rel=1e-12)


def test_absent_pedestrians_are_ignored():
    t, xy = straight()
    peds = np.full((t.size, 2, 3), np.nan)
    peds[10:20, 1] = [2.0, 0.5, 0.0]
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0), ped_pose=peds)
    # Present only while the robot is at x = 1.0..1.9: nearest at x = 1.9, 0.6^2 + 0.5^2.
    assert out["min_clearance_center"] == pytest.approx(math.hypot(0.1, 0.5), abs=1e-9)


def head_on_plan(t_now, y, x0=5.0, speed=1.0, duration=10.0):
    """A plan driving along -x at height y from (x0 + ..., y), absolute times from t_now."""
    tau = t_now + np.linspace(0, duration, 11)
    return np.stack([x0 - speed * (tau - t_now), np.full_like(tau, y), tau], axis=1)


def test_pass_side_left_right_and_far():
    ped = np.array([[0.0, 0.0, 0.0]])  # at the origin walking +x
    vel = np.array([[1.0, 0.0]])
    assert m.pass_side(head_on_plan(0.0, 0.5), 0.0, ped, vel)[0] == 1  # on its left
    assert m.pass_side(head_on_plan(0.0, -0.5), 0.0, ped, vel)[0] == -1  # on its right
    assert m.pass_side(head_on_plan(0.0, 3.0), 0.0, ped, vel)[0] == 0  # not near


def test_pass_side_crossing_in_front_and_behind():
    # The pedestrian walks +x at 1 m/s; the robot crosses its line from its right (y < 0) to its
    # left at 2 m/s along x = 1: ahead of it if it crosses before the pedestrian gets there.
    ped, vel = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0]])
    tau = np.linspace(0, 4, 9)
    front = np.stack([np.full_like(tau, 1.0), -1.0 + 2 * tau, tau], axis=1)
    late = np.stack([np.full_like(tau, 1.0), -4.0 + 2 * tau, tau], axis=1)
    assert m.pass_side(front, 0.0, ped, vel)[0] == 1  # counter-clockwise around it
    assert m.pass_side(late, 0.0, ped, vel)[0] == -1  # behind it: clockwise


def test_side_switches_left_then_right():
    # Ticks 0-2 plan to pass on the left, ticks 3-5 on the right, tick 6 left again: two flips.
    ys = [0.5, 0.5, 0.5, -0.5, -0.5, -0.5, 0.5]
    t = DT * np.arange(len(ys))
    ped = np.stack([t * 1.0, np.zeros_like(t), np.zeros_like(t)], axis=1)[:, None, :]
    vel = np.broadcast_to(np.array([1.0, 0.0]), (len(ys), 1, 2))
    plans = [head_on_plan(tk, y, x0=5.0) for tk, y in zip(t, ys)]
    assert m.side_switches(plans, t, ped, vel) == 2
    same = [head_on_plan(tk, 0.5, x0=5.0) for tk in t]
    assert m.side_switches(same, t, ped, vel) == 0


def test_count_side_switches_keeps_last_side_over_gaps():
    sides = np.array([[1, 0], [0, -1], [-1, -1], [0, 0], [-1, 1]])
    assert m.count_side_switches(sides) == 2


def test_tick_statistics_match_numpy():
    rng = np.random.default_rng(0)
    ms = rng.gamma(2.0, 5.0, size=101)
    t, xy = straight()
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0), tick_ms=ms)
    assert out["tick_ms_median"] == np.median(ms)
    assert out["tick_ms_p95"] == np.percentile(ms, 95)
    assert out["tick_ms_max"] == ms.max()


def test_step_velocity_and_bad_input():
    t, xy = straight(speed=1.5)
    v = m.step_velocity(t, xy)
    np.testing.assert_allclose(v[:-1], [[1.5, 0.0]] * (t.size - 1), rtol=1e-12)
    assert np.all(v[-1] == 0)
    with pytest.raises(ValueError, match="xy"):
        m.compute_metrics(t, xy[:-1], start=(0, 0), goal=(1, 0))
    bad = xy.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        m.compute_metrics(t, bad, start=(0, 0), goal=(1, 0))
    with pytest.raises(ValueError, match="ped_pose"):
        m.compute_metrics(t, xy, start=(0, 0), goal=(1, 0), ped_pose=np.zeros((3, 1, 3)))


# --- the benchmark's metrics -------------------------------------------------------------------


def test_person_walking_into_a_standing_robot_is_the_persons_collision():
    # the two passes of test_collision_onsets_and_intimate_zone: the robot stands still
    y = np.concatenate([np.linspace(-2, 2, 41), np.linspace(2, -2, 41)[1:]])
    t = DT * np.arange(y.size)
    xy = np.zeros((t.size, 2))
    theta = np.where(np.arange(y.size) < 41, np.pi / 2, -np.pi / 2)
    peds = np.stack([np.zeros_like(y), y, theta], axis=1)[:, None, :]
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0), ped_pose=peds)
    assert out["collisions_person_on_robot"] == 2
    assert out["collisions_robot_on_person"] == 0


def test_robot_driving_into_a_standing_person_is_the_robots_collision():
    t, xy = straight(speed=1.0, duration=5.0)  # along +x through a person standing at x = 2
    peds = np.tile([2.0, 0.0, np.pi / 2], (t.size, 1))[:, None, :]
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0), ped_pose=peds)
    assert out["collisions"] == 1
    assert out["collisions_robot_on_person"] == 1 and out["collisions_person_on_robot"] == 0


def test_the_faster_of_two_closing_agents_collides():
    # head on along x: the robot at 0.5 m/s, the person at 1.5 m/s towards it (their
    # closing speeds 0.5 and 1.5), then the same with the speeds swapped
    for v_robot, v_person, robots in ((0.5, 1.5, 0), (1.5, 0.5, 1)):
        t = DT * np.arange(40)
        xy = np.stack([v_robot * t, np.zeros_like(t)], axis=1)
        px = 4.0 - v_person * t
        peds = np.stack([px, np.zeros_like(t), np.full_like(t, np.pi)], axis=1)[:, None, :]
        out = m.compute_metrics(t, xy, start=(0, 0), goal=(9, 0), ped_pose=peds)
        assert out["collisions"] == 1
        assert out["collisions_robot_on_person"] == robots
        assert out["collisions_person_on_robot"] == 1 - robots


def test_split_adds_up_to_the_onsets():
    rng = np.random.default_rng(3)
    for _ in range(20):
        t = DT * np.arange(60)
        xy = np.cumsum(rng.normal(0, 0.15, (60, 2)), axis=0)
        peds = np.concatenate(
            [np.cumsum(rng.normal(0, 0.15, (60, 3, 2)), axis=0), rng.uniform(-3, 3, (60, 3, 1))],
            axis=2,
        )
        peds[rng.random((60, 3)) < 0.1] = np.nan  # people absent now and then
        out = m.compute_metrics(t, xy, start=xy[0], goal=(50, 50), ped_pose=peds)
        assert (
            out["collisions_robot_on_person"] + out["collisions_person_on_robot"]
            == (out["collisions"])
        )


def test_intrusion_shares_and_danger_frequency():
    # the robot stands at the origin for 10 s (101 samples); a person stands at distance d(k):
    # 50 intervals at 0.5 m, 30 at 1.0 m, 20 at 2.0 m (centre to centre)
    t = DT * np.arange(101)
    xy = np.zeros((101, 2))
    d = np.concatenate([np.full(50, 0.5), np.full(30, 1.0), np.full(21, 2.0)])
    peds = np.stack([d, np.zeros(101), np.zeros(101)], axis=1)[:, None, :]
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0), ped_pose=peds)
    # robot surface to person centre: 0.3 (intimate), 0.8 (personal), 1.8 (social)
    assert out["intimate_intrusions"] == pytest.approx(0.5, abs=1e-12)
    assert out["personal_intrusions"] == pytest.approx(0.3, abs=1e-12)
    assert out["social_intrusions"] == pytest.approx(0.2, abs=1e-12)
    # surface to surface (the person faces +x: half depth 0.15 along x): 0.15, 0.65, 1.65 m;
    # under 0.2 m only the first 50 intervals
    assert out["danger_frequency"] == pytest.approx(0.5, abs=1e-12)
    assert out["min_distance"] == pytest.approx(0.5 - 0.15 - 0.2, abs=1e-12)


def _minutes_of(cells):
    """Ticks for ``cells[k] = [(count, n), ...]``: minute ``k`` holds ``n`` ticks
    sensing ``count`` people for each pair, in that order; returns ``(t, people)``."""
    t, people = [], []
    for k, pairs in enumerate(cells):
        row = [c for c, n in pairs for _ in range(n)]
        # inside (60 k, 60 (k + 1)] s from the first tick (at 0.5 s), as per_minute counts
        start = 60.0 * k + (0.5 if k == 0 else 1.0)
        t += (start + 58.5 * np.arange(len(row)) / len(row)).tolist()
        people += row
    return np.array(t), np.array(people)


def test_equal_load_recovers_a_multiplicative_minute_and_crowd_effect():
    # tick = A_m G_c exactly, on an unbalanced design: the fit returns A_m G_ref, ref the
    # most frequent count (1 here: 450 of the ticks)
    a, g = [10.0, 12.0, 9.0], {0: 1.0, 1: 1.5, 3: 2.5}
    cells = [[(0, 200), (1, 100)], [(1, 250), (3, 30)], [(1, 100), (3, 120), (0, 5)]]
    t, people = _minutes_of(cells)
    minute = np.floor(t / 60.0).astype(int)
    tick = np.array([a[k] * g[c] for k, c in zip(minute, people)])
    got = m.per_minute_at_equal_load(t, tick, people)
    np.testing.assert_allclose(got, [x * g[1] for x in a], rtol=1e-12)


def test_equal_load_is_the_geometric_mean_in_a_balanced_design():
    # every minute sees each count equally often: the level of minute m at the reference
    # count is exp(mean_m - mean + mean_ref) of the log ticks (the balanced two-way layout's
    # least squares), so minutes compare as their own geometric means
    cells = [[(0, 150), (2, 150), (5, 150)]] * 4
    t, people = _minutes_of(cells)
    tick = np.exp(np.random.default_rng(0).normal(2.0, 0.4, t.size)) * (1.0 + people)
    y, minute = np.log(tick), np.floor(t / 60.0).astype(int)
    ref = 0  # every count is as frequent: the first, as np.argmax picks it
    want = [np.exp(y[minute == k].mean() - y.mean() + y[people == ref].mean()) for k in range(4)]
    got = m.per_minute_at_equal_load(t, tick, people)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    geo = [np.exp(y[minute == k].mean()) for k in range(4)]
    np.testing.assert_allclose(np.divide(got, got[0]), np.divide(geo, geo[0]), rtol=1e-12)


def test_a_tick_that_follows_the_crowd_has_no_trend_at_equal_load():
    # the planner's time depends on the people alone (3 ms + 4 ms a person) and the crowd
    # grows: the p95 per minute rises from 7 to 15 ms, the level at equal load not at all
    cells = [[(0, 500), (1, 100)], [(1, 300), (2, 300)], [(2, 300), (3, 300)], [(3, 600)]]
    t, people = _minutes_of(cells)
    tick = 3.0 + 4.0 * people
    p95 = m.per_minute(t, tick, lambda v: np.percentile(v, 95))
    assert (p95[0], p95[-1]) == (7.0, 15.0)
    level = m.per_minute_at_equal_load(t, tick, people)
    np.testing.assert_allclose(level, [level[0]] * 4, rtol=1e-12)


def test_equal_load_where_minutes_share_no_count_or_have_no_ticks():
    # minute 0 saw nobody, minute 1 always three people: not comparable
    t, people = _minutes_of([[(0, 100)], [(3, 100)]])
    assert m.per_minute_at_equal_load(t, np.ones(t.size), people) is None
    # a minute whose ticks are all NaN (the planner busy: latency mode) has no level
    t, people = _minutes_of([[(0, 50), (1, 50)], [(0, 50), (1, 50)], [(1, 100)]])
    tick = np.where((t > 60.0) & (t <= 120.0), np.nan, 2.0 + people)
    got = m.per_minute_at_equal_load(t, tick, people)
    assert got[1] is None and got[0] == pytest.approx(got[2], rel=1e-12)
    assert m.per_minute_at_equal_load(np.zeros(0), np.zeros(0), np.zeros(0)) == []
    with pytest.raises(ValueError, match="^t, tick_ms and people must have the same shape"):
        m.per_minute_at_equal_load(t, tick[:-1], people)


def test_benchmark_metrics_without_people():
    t, xy = straight()
    out = m.compute_metrics(t, xy, start=(0, 0), goal=(5, 0))
    for name in m.BENCHMARK_METRIC_NAMES:
        assert name in out
    assert out["min_distance"] is None and out["danger_frequency"] == 0.0


def test_per_minute_by_hand():
    per_minute = m.per_minute
    # 600 s of 0.1 s ticks: ten minutes, (60 m, 60 (m + 1)] s, the first also holding t = 0
    t = 0.1 * np.arange(6001)
    v = np.arange(6001.0)
    assert per_minute(t, v, np.max) == [600.0 * (m + 1) for m in range(10)]
    assert per_minute(t, v, np.min) == [0.0] + [600.0 * m + 1 for m in range(1, 10)]
    p95 = per_minute(t, v, lambda x: np.percentile(x, 95))
    assert p95[3] == pytest.approx(np.percentile(np.arange(1801.0, 2401.0), 95))
    # a minute begun counts; NaN values are left out, a minute without any is None
    t = 0.1 * np.arange(701)
    v = np.where(t > 60.0, np.nan, 1.0)
    assert per_minute(t, v, np.max) == [1.0, None]
    assert per_minute(np.zeros(0), np.zeros(0), np.max) == []
