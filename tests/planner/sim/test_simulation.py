"""The simulation loop of method §10: with a stand-in planner (fast) and with RRTX (end to end)."""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from planner.sim import scenes
from planner.sim import simulation as sim
from planner.sim.metrics import METRIC_NAMES


@pytest.fixture(scope="module")
def sidewalk():
    return scenes.sidewalk(seed=0)


def straight_run(scene, start, goal, reachable=True, **kw):
    cfg = sim.RunConfig(start=start, goal=goal, cost="length", **kw).resolve(scene)
    planner = sim.StraightLineNavigator(cfg.goal, reachable=reachable)
    return sim.simulate(scene, cfg, planner=planner), planner


def test_loop_reaches_goal_at_two_metres_per_second(sidewalk):
    result, planner = straight_run(sidewalk, (3.0, -9.0), (3.0, -1.0))
    assert result.outcome == "goal"
    # 8 m at 2 m/s: within 0.2 m after 3.9 s, the first tick at or after it is 3.9 s.
    np.testing.assert_allclose(result.t, 0.1 * np.arange(result.t.size), atol=1e-12)
    assert result.t[-1] == pytest.approx(3.9)
    assert result.metrics["time_to_goal"] == pytest.approx(3.9)
    speed = np.linalg.norm(np.diff(result.xy, axis=0), axis=1) / 0.1
    assert speed.max() <= 2.0 + 1e-9
    assert result.metrics["success"] is True
    assert result.metrics["path_length_ratio"] == pytest.approx(7.8 / 8.0, rel=1e-9)
    assert len(planner.humans) == result.t.size  # one step a tick


def test_ground_truth_pedestrians_and_sensing(sidewalk):
    result, planner = straight_run(sidewalk, (3.0, -9.0), (-2.3, 3.0), time_limit=6.0)
    cfg = result.config
    for k in range(0, result.t.size, 7):
        index, poses, _ = sidewalk.crowd.state(cfg.t0 + result.t[k])
        cols = [int(np.nonzero(result.ped_ids == sidewalk.crowd.ids[i])[0][0]) for i in index]
        np.testing.assert_array_equal(result.ped_pose[k, cols], poses)
        assert np.isnan(
            result.ped_pose[k, np.setdiff1d(np.arange(result.ped_ids.size), cols)]
        ).all()
        near = np.linalg.norm(poses[:, :2] - result.xy[k], axis=1) <= 4.0
        np.testing.assert_array_equal(result.sensed[k, cols], near)
        # The planner was given exactly the sensed pedestrians, with the tick's time.
        given, t_given = planner.humans[k]
        np.testing.assert_array_equal(given, poses[near])
        assert t_given == pytest.approx(result.t[k])


def test_unreachable_goal_waits_and_reports(sidewalk):
    result, _ = straight_run(sidewalk, (3.0, -9.0), (3.0, -1.0), reachable=False, time_limit=2.0)
    assert result.outcome == "time_limit"
    assert result.metrics["success"] is False and result.metrics["time_to_goal"] is None
    assert np.all(result.xy == result.xy[0])  # the robot waited
    assert result.time_no_path == pytest.approx(2.0)
    assert result.metrics["time_not_moving"] == pytest.approx(2.0)


def test_static_collision_ends_the_run(sidewalk):
    pole = sidewalk.circles[0]
    # Straight through a pole: the stand-in planner ignores obstacles, the simulation does not.
    start, goal = (pole[0] + 2.0, pole[1]), (pole[0] - 1.5, pole[1])
    result, _ = straight_run(sidewalk, start, goal)
    assert result.outcome == "collision"
    gap = sidewalk.static_clearance(result.xy[-1])
    assert gap < 0.2 and np.all(sidewalk.static_clearance(result.xy[:-1]) >= 0.2)


def test_outputs_written(sidewalk, tmp_path):
    result, _ = straight_run(sidewalk, (3.0, -9.0), (3.0, -1.0))
    result.write(tmp_path)
    with open(tmp_path / "trajectory.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "x", "y", "vx", "vy"]
    table = np.array(rows[1:], dtype=float)
    np.testing.assert_allclose(table[:, 0], result.t, atol=1e-9)
    np.testing.assert_allclose(table[:, 1:3], result.xy, atol=1e-6)
    # vx, vy hold until the next sample: integrating them gives the next position.
    np.testing.assert_allclose(table[:-1, 1:3] + 0.1 * table[:-1, 3:5], table[1:, 1:3], atol=1e-5)
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert set(METRIC_NAMES) <= set(data)
    assert data["outcome"] == "goal" and data["success"] is True


def test_bad_config(sidewalk):
    with pytest.raises(ValueError, match="^cost must be one of"):
        sim.RunConfig(cost="fast").resolve(sidewalk)
    with pytest.raises(ValueError, match="^model must be one of"):
        sim.RunConfig(model="lstm").resolve(sidewalk)
    with pytest.raises(ValueError, match="^t0 must be a time in"):
        sim.RunConfig(t0=-3.0).resolve(sidewalk)
    with pytest.raises(ValueError, match="^start .* inside a static obstacle"):
        sim.RunConfig(start=tuple(sidewalk.circles[1, :2])).resolve(sidewalk)
    with pytest.raises(ValueError, match="^time_limit"):
        sim.RunConfig(time_limit=math.inf).resolve(sidewalk)


def check_run(scene, result):
    """Properties every run has: 0.1 s ticks, at most 2 m/s, never inside a static obstacle,
    plans that start at the robot at the tick's time."""
    np.testing.assert_allclose(result.t, 0.1 * np.arange(result.t.size), atol=1e-12)
    speed = np.linalg.norm(np.diff(result.xy, axis=0), axis=1) / 0.1
    assert speed.max(initial=0.0) <= 2.0 + 1e-9
    assert np.all(scene.static_clearance(result.xy) >= 0.2 - 1e-9)
    assert result.outcome in sim.OUTCOMES
    assert any(len(plan) for plan in result.plans)  # the checks below see some plans
    for k, plan in enumerate(result.plans):
        if len(plan):
            np.testing.assert_allclose(plan[0, :2], result.xy[k], atol=1e-9)
            assert plan[0, 2] == pytest.approx(result.t[k], abs=1e-6)
            assert np.all(np.diff(plan[:, 2]) > 0)  # time runs forward along a plan
            steps = np.linalg.norm(np.diff(plan[:, :2], axis=0), axis=1)
            assert np.all(steps <= 2.0 * np.diff(plan[:, 2]) + 1e-9)  # feasible at 2 m/s


@pytest.mark.biwi
def test_rrtx_replay_on_biwi_hotel(biwi_dir):
    scene = scenes.biwi_hotel(biwi_dir)
    cfg = sim.RunConfig(t0=30.0, time_limit=2.5, n_init=400, cost="danger", model="sm")
    result = sim.simulate(scene, cfg)
    check_run(scene, result)
    assert result.outcome in ("goal", "time_limit")
    assert np.any(result.sensed)  # there were people around
    m = result.metrics
    assert m["min_clearance_center"] is not None and m["tick_ms_median"] > 0


def test_rrtx_crossing_the_sidewalk_reaches_the_goal(sidewalk):
    cfg = sim.RunConfig(start=(3.0, -4.0), goal=(-2.3, -3.0), cost="length", n_init=800)
    result = sim.simulate(sidewalk, cfg)
    check_run(sidewalk, result)
    assert result.outcome == "goal"
    assert result.metrics["path_length_ratio"] >= 0.95  # the robot stops within 0.2 m


@pytest.mark.slow
@pytest.mark.biwi
def test_tick_timing_every_pedestrian_in_range(biwi_dir):
    # method §13: replanning per tick on a Hotel replay with every pedestrian in range, >= 3000
    # nodes. The figures are reported (printed); the targets are checked by `hrnav bench`.
    scene = scenes.biwi_hotel(biwi_dir)
    cfg = sim.RunConfig(t0=640.0, time_limit=1.0, cost="danger", model="sm")
    out = sim.tick_timing(scene, cfg, n_nodes=3000)
    print("tick timing (every pedestrian in range):", out)
    assert out["pedestrians_mean"] >= 5
    assert 0 < out["tick_ms_median"] <= out["tick_ms_p95"] <= out["tick_ms_max"]


def test_rrtx_unreachable_goal_waits_and_reports(sidewalk):
    # A closed box of four walls around the goal: no path exists; the robot must wait, not crash.
    gx, gy, h, w = 2.0, 0.0, 1.0, 0.1
    walls = (
        np.array([[gx - h, gy - h], [gx + h, gy - h], [gx + h, gy - h + w], [gx - h, gy - h + w]]),
        np.array([[gx - h, gy + h - w], [gx + h, gy + h - w], [gx + h, gy + h], [gx - h, gy + h]]),
        np.array([[gx - h, gy - h], [gx - h + w, gy - h], [gx - h + w, gy + h], [gx - h, gy + h]]),
        np.array([[gx + h - w, gy - h], [gx + h, gy - h], [gx + h, gy + h], [gx + h - w, gy + h]]),
    )
    boxed = dataclasses.replace(sidewalk, polygons=sidewalk.polygons + walls)
    cfg = sim.RunConfig(start=(3.0, -6.0), goal=(gx, gy), cost="length", n_init=300, time_limit=1.5)
    result = sim.simulate(boxed, cfg)
    assert result.outcome == "time_limit" and result.metrics["success"] is False
    assert result.time_no_path == pytest.approx(1.5)
    assert np.all(result.xy == result.xy[0])
