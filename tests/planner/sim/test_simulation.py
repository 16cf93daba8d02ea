"""The simulation loop of method §10: with a stand-in planner (fast) and with RRTX (end to end)."""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from planner import HumanRect
from planner.navigator import follow_plan
from planner.obstacles import segments_in_collision
from planner.sim import planners, scenes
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
    assert rows[0] == ["t", "x", "y", "vx", "vy", "goal"]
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
    with pytest.raises(ValueError, match="^sampling must be one of spacetime, spatial"):
        sim.RunConfig(sampling="temporal").resolve(sidewalk)


def check_run(scene, result):
    """Properties every run has: 0.1 s ticks, at most 2 m/s, never inside a static obstacle,
    plans that start at the robot at the time of the tick they were made at."""
    np.testing.assert_allclose(result.t, 0.1 * np.arange(result.t.size), atol=1e-12)
    speed = np.linalg.norm(np.diff(result.xy, axis=0), axis=1) / 0.1
    assert speed.max(initial=0.0) <= 2.0 + 1e-9
    assert np.all(scene.static_clearance(result.xy) >= 0.2 - 1e-9)
    assert result.outcome in sim.OUTCOMES
    assert any(len(plan) for plan in result.plans)  # the checks below see some plans
    for k, plan in enumerate(result.plans):
        if len(plan):
            j = result.plan_from[k]  # the tick it was made at (earlier with latency)
            np.testing.assert_allclose(plan[0, :2], result.xy[j], atol=1e-9)
            assert plan[0, 2] == pytest.approx(result.t[j], abs=1e-6)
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
def test_rrtx_timed_danger_on_biwi_hotel(biwi_dir):
    """The timed danger cost (method §5b) end to end: ``hrnav simulate --model sm-timed``'s
    run, and the planner name of the benchmark, with the same run properties as the others."""
    scene = scenes.biwi_hotel(biwi_dir)
    cfg = sim.RunConfig(t0=30.0, time_limit=2.5, n_init=400, cost="danger", model="sm-timed")
    assert planners.benchmark_name("rrtx", "danger", "sm-timed") == "rrtx-sm-timed"
    assert "rrtx-sm-timed" in planners.PLANNER_NAMES
    result = planners.simulate(scene, cfg)
    check_run(scene, result)
    assert result.outcome in ("goal", "time_limit")
    assert np.any(result.sensed)
    m = result.metrics_json()
    assert m["model"] == "sm-timed" and m["planner"] == "rrtx-sm-timed"
    assert m["tick_compiles"] == 0  # every timed kernel compiled before the start


@pytest.mark.slow
@pytest.mark.biwi
def test_tick_timing_every_pedestrian_in_range(biwi_dir, monkeypatch):
    # method §13: replanning per tick on a Hotel replay with every pedestrian in range, >= 3000
    # nodes. The figures are reported (printed); the targets are checked by `hrnav bench`.
    scene = scenes.biwi_hotel(biwi_dir)
    cfg = sim.RunConfig(t0=640.0, time_limit=1.0, cost="danger", model="sm")
    runs = []
    simulate = sim.simulate
    monkeypatch.setattr(sim, "simulate", lambda *a, **k: runs.append(simulate(*a, **k)) or runs[-1])
    out = sim.tick_timing(scene, cfg, n_nodes=3000)
    print("tick timing (every pedestrian in range):", out)
    (run,) = runs
    # every person the recording has at each tick's time was there and sensed (brute force
    # over the crowd's own poses), on a graph of at least 3,000 nodes
    people = [len(scene.crowd.state(cfg.t0 + t)[1]) for t in run.t]
    assert out["ticks"] == run.t.size == 11
    assert out["pedestrians_mean"] == pytest.approx(np.mean(people)) and min(people) >= 5
    assert np.array_equal(run.sensed, np.all(np.isfinite(run.ped_pose), axis=2))
    assert run.metrics["graph_nodes_max"] >= 3000
    # the figures are the statistics of the ticks' own times
    ms = np.asarray(run.tick_ms, float)
    assert out["tick_ms_median"] == pytest.approx(np.median(ms))
    assert out["tick_ms_p95"] == pytest.approx(np.percentile(ms, 95))
    assert out["tick_ms_max"] == pytest.approx(ms.max()) and ms.min() > 0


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


# -- goals, patrols, latency, discovered obstacles, long-run metrics --------------------------


def test_goals_visited_in_order_and_the_goal_column(sidewalk, tmp_path):
    goals = ((3.0, -5.0), (1.0, -5.0), (1.0, -8.0))
    result, planner = straight_run(sidewalk, (3.0, -9.0), None, goals=goals, time_limit=10.0)
    assert result.outcome == "goal" and result.metrics["goals_reached"] == 3
    np.testing.assert_allclose(planner.goal, goals[-1])
    # the goal column steps 0 -> 1 -> 2, each step at a tick where the robot is at the goal
    g = result.goal_index
    assert g[0] == 0 and g[-1] == 2 and np.all(np.diff(g) >= 0)
    for k in np.flatnonzero(np.diff(g)):
        assert np.linalg.norm(result.xy[k] - goals[g[k]]) <= 0.2
    legs = np.linalg.norm(np.diff(np.array([(3.0, -9.0), *goals]), axis=0), axis=1).sum()
    assert result.metrics["path_length_ratio"] == pytest.approx(
        np.linalg.norm(np.diff(result.xy, axis=0), axis=1).sum() / legs
    )
    result.write(tmp_path)
    with open(tmp_path / "trajectory.csv") as f:
        rows = list(csv.reader(f))
    np.testing.assert_array_equal(np.array([r[5] for r in rows[1:]], dtype=int), g)


def test_patrol_goes_back_and_forth_until_the_time_limit(sidewalk):
    result, _ = straight_run(sidewalk, (3.0, -9.0), (3.0, -5.0), patrol=True, time_limit=12.0)
    assert result.outcome == "time_limit" and result.metrics["success"] is True
    # an arrival at each end in turn, a 4 m leg at 2 m/s apart (to within a tick: the robot
    # arrives within 0.2 m, and stands one tick at each end)
    switch = np.flatnonzero(np.diff(result.goal_index) != 0)
    ends = np.array([(3.0, -5.0), (3.0, -9.0)])
    for j, k in enumerate(switch):
        assert np.linalg.norm(result.xy[k] - ends[j % 2]) <= 0.2
    gaps = np.diff(result.t[switch])
    assert np.all((gaps >= 1.9 - 1e-9) & (gaps <= 2.1 + 1e-9))
    last = np.linalg.norm(result.xy[-1] - ends[len(switch) % 2]) <= 0.2
    assert result.metrics["goals_reached"] == len(switch) + last >= 5
    assert set(result.goal_index.tolist()) == {0, 1}
    assert result.config.goals == ((3.0, -5.0), (3.0, -9.0))


class Crossing:
    """One person walking across the sidewalk at 1.2 m/s, through the robot's straight path
    from (0.5, -8) to (0.5, 2) about 2.5 s into the run (a Pedestrians of the protocol)."""

    def reset(self, t0):
        self.t = 0.0

    def state(self):
        x = 3.5 - 1.2 * self.t
        return np.array([7]), np.array([[x, -3.0, np.pi]]), np.array([[-1.2, 0.0]])

    def step(self, dt, robot_xy, robot_velocity):
        self.t += dt


def crossing_run(sidewalk, latency):
    cfg = sim.RunConfig(
        start=(0.5, -8.0),
        goal=(0.5, 2.0),
        cost="length",
        n_init=700,
        seed=3,
        time_limit=8.0,
        latency=latency,
    )
    return sim.simulate(sidewalk, cfg, pedestrians=Crossing())


@pytest.mark.parametrize("latency", [0.5, "measured"])
def test_latency_executes_the_stale_plan_for_the_planning_time(sidewalk, latency):
    result = crossing_run(sidewalk, latency)
    check_run(sidewalk, result)
    ms, came = result.tick_ms, result.plan_from
    calls = np.flatnonzero(np.isfinite(ms))
    wait = [sim.planning_ticks(latency, ms[j] / 1e3, 0.1) for j in calls]
    # the planner is called when it is free: each call waits for the previous one's plan
    np.testing.assert_array_equal(calls[1:], (calls + wait)[:-1])
    # the plan of the call at tick j takes over at j + wait, and runs until the next one
    want = np.full(result.t.size, -1)
    for j, n in zip(calls, wait):
        want[j + n :] = j
    np.testing.assert_array_equal(came, want)
    if latency == 0.5:
        assert set(wait) == {5}
    assert result.metrics["latency_ticks_mean"] == pytest.approx(np.mean(wait))
    assert result.metrics["ticks_late"] == int(np.sum(ms[calls] > 100.0))
    # the robot moves along the plan it executes (the stale one), at most 2 m/s
    for k in range(result.t.size - 1):
        v = follow_plan(result.plans[k], result.t[k], result.xy[k], 0.1, 2.0)
        np.testing.assert_allclose(result.xy[k + 1], result.xy[k] + 0.1 * v, atol=1e-9)


@pytest.mark.parametrize("latency", [0.0, 0.3, "measured"])
def test_a_late_plan_matters(sidewalk, latency):
    """A walker crosses the robot's path; the planner holds the robot where it is when it sees
    someone within 2 m. Without latency the robot stops at the tick it sees the walker; with
    latency it goes on along the stale plan until the new one takes over: a planning call
    that takes 0.25 s (measured) or a fixed 0.3 s lets it drive 3 ticks blind, 0.2 m each."""
    cfg = sim.RunConfig(start=(0.5, -8.0), goal=(0.5, 2.0), cost="length", time_limit=3.0)
    cfg = dataclasses.replace(cfg, latency=latency)
    delay = 0.25 if latency == "measured" else 0.0
    planner = sim.StraightLineNavigator((0.5, 2.0), stop_within=2.0, delay=delay)
    result = sim.simulate(sidewalk, cfg, planner=planner, pedestrians=Crossing())
    near = np.linalg.norm(result.ped_pose[:, 0, :2] - result.xy, axis=1) <= 2.0
    k_seen = int(np.flatnonzero(near)[0])
    calls = np.flatnonzero(np.isfinite(result.tick_ms))
    first = calls[calls >= k_seen][0]  # the first planning call that sees the walker
    wait = sim.planning_ticks(cfg.latency, result.tick_ms[first] / 1e3, 0.1)
    takeover = first + wait
    if latency == 0.0:
        assert takeover == k_seen
    else:
        assert wait == 3 and takeover - k_seen >= 3
    steps = np.linalg.norm(np.diff(result.xy, axis=0), axis=1)
    np.testing.assert_allclose(steps[k_seen:takeover], 0.2, atol=1e-9)  # blind, stale plan
    # the new plan holds the robot where it was when the call was made: it goes back there
    # (a timed plan says where to be when), so its farthest point is where the plan took over
    y = result.xy[:, 1]
    assert y[takeover] == pytest.approx(y[k_seen] + 0.2 * (takeover - k_seen), abs=1e-9)
    assert y[takeover] == pytest.approx(y[k_seen : takeover + 10].max(), abs=1e-12)
    assert np.all(result.plan_from[k_seen:takeover] < k_seen)


def test_without_latency_the_new_plan_acts_at_once(sidewalk):
    result = crossing_run(sidewalk, 0.0)
    np.testing.assert_array_equal(result.plan_from, np.arange(result.t.size))
    assert np.all(np.isfinite(result.tick_ms)) and result.metrics["latency_ticks_mean"] == 0.0
    k_seen = int(np.flatnonzero(result.sensed.any(axis=1))[0])
    rect = [HumanRect(result.ped_pose[k_seen, 0])]
    plan = result.plans[k_seen]
    assert not segments_in_collision(plan[:-1, :2], plan[1:, :2], rect, 0.2).any()


def test_discovered_obstacles_join_the_planner_and_are_never_touched(sidewalk):
    cfg = sim.RunConfig(
        start=(-0.2, -9.5),
        goal=(-1.2, 3.0),
        cost="length",
        n_init=900,
        time_limit=15.0,
        discover_obstacles=True,
    )
    seen = []

    class Watch:
        def start(self, scene, config, planner, model):
            assert planner.planner._obstacles == []  # nothing is known a priori

        def tick(self, state, planner):
            seen.append((state.robot.copy(), len(planner.planner._obstacles)))

        def end(self, result):
            pass

    result = sim.simulate(sidewalk, cfg, observer=Watch())
    check_run(sidewalk, result)  # never inside an obstacle
    assert result.outcome == "goal"
    obstacles = sidewalk.obstacles()
    for k, (_, known) in enumerate(seen[:-1]):
        # the planner holds exactly the obstacles that came within 4 m so far
        near = [
            any(sim.obstacle_distance(ob, p) <= 4.0 for p, _ in seen[: k + 1]) for ob in obstacles
        ]
        assert known == sum(near)
    assert seen[-1][1] >= 3  # it walked past the bench and poles


def test_long_run_metrics_in_metrics_json(sidewalk, tmp_path):
    result, _ = straight_run(sidewalk, (3.0, -9.0), (3.0, -1.0))
    result.write(tmp_path)
    data = json.loads((tmp_path / "metrics.json").read_text())
    for key in (
        "goals_reached",
        "graph_nodes_max",
        "rss_mb_max",
        "tick_ms_p95_per_minute",
        "latency_ticks_mean",
        "ticks_late",
    ):
        assert key in data
    assert data["goals_reached"] == 1 and data["graph_nodes_max"] is None  # no graph
    assert data["rss_mb_max"] > 0 and len(data["tick_ms_p95_per_minute"]) == 1
    # one minute: the mean over the run's ticks of the people sensed
    people = result.sensed.sum(axis=1)
    np.testing.assert_allclose(data["humans_sensed_per_minute"], [people.mean()], rtol=1e-12)
    # and, with one minute, the typical tick at equal load is the geometric mean of the ticks
    # that sensed the most frequent count (the fit has one level per count there)
    counts, n = np.unique(people, return_counts=True)
    ms = np.asarray(result.tick_ms)[people == counts[np.argmax(n)]]
    want = np.exp(np.mean(np.log(ms[np.isfinite(ms) & (ms > 0)])))
    np.testing.assert_allclose(data["tick_ms_per_minute_at_equal_load"], [want], rtol=1e-9)


def test_bad_long_run_config(sidewalk):
    with pytest.raises(ValueError, match="^latency must be measured or a number"):
        sim.RunConfig(latency=-1.0).resolve(sidewalk)
    with pytest.raises(ValueError, match="^latency must be measured or a number"):
        sim.RunConfig(latency="fast").resolve(sidewalk)
    with pytest.raises(ValueError, match="^goals must hold at least one goal"):
        sim.RunConfig(goals=()).resolve(sidewalk)
    with pytest.raises(ValueError, match=r"^goal \(30, 0\) is outside the map"):
        sim.RunConfig(goals=((1.0, 1.0), (30.0, 0.0))).resolve(sidewalk)
    with pytest.raises(ValueError, match=r"^time_limit 500 s is longer than the .* t0 = 20 s"):
        sim.RunConfig(time_limit=500.0).resolve(sidewalk)


def test_danger_models_by_name_and_the_gmm_on_the_sm_gmr_scale():
    """``gmm``, ``gmm-line`` and ``gmm-box`` are one fitted mixture with three danger indices;
    on edges near people the default (conditional) GMM PDI has the GMR's scale, the paper's
    line integral and the plain box masses are one and two orders of magnitude below it."""
    import hrdanger as hd

    gmm, line, box, gmr = (sim.load_danger_model(m) for m in ("gmm", "gmm-line", "gmm-box", "gmr"))
    assert (gmm.pdi, line.pdi, box.pdi) == ("conditional", "line", "box")
    for other in (line, box):
        np.testing.assert_array_equal(other.means, gmm.means)
        np.testing.assert_array_equal(other.covs, gmm.covs)
    with pytest.raises(ValueError, match="model must be one of"):
        sim.load_danger_model("gmm-area")
    rng = np.random.default_rng(0)
    s = rng.uniform(-6, 6, (3000, 2))
    ang = rng.uniform(-np.pi, np.pi, 3000)
    e = s + rng.uniform(0.2, 1.0, (3000, 1)) * np.stack([np.cos(ang), np.sin(ang)], -1)
    people = np.c_[rng.uniform(-6, 6, (8, 2)), rng.uniform(-np.pi, np.pi, 8)]
    models = {"gmr": gmr, "gmm": gmm, "line": line, "box": box}
    pdi = {k: np.asarray(hd.edge_costs(m, s, e, people)[1]) for k, m in models.items()}
    near = pdi["gmr"] > 1e-2
    assert near.sum() > 500
    ratio = {k: np.median(pdi["gmr"][near] / np.maximum(p[near], 1e-30)) for k, p in pdi.items()}
    assert 0.8 < ratio["gmm"] < 1.25
    assert ratio["box"] > 8 and ratio["line"] > 30


def test_only_a_danger_aware_navigator_judges_its_retiming_by_the_timed_danger(sidewalk):
    # docs/rrtx.md choice 19: an untimed danger cost is judged by the calibrated SM in time;
    # a timed cost judges itself; the length cost knows no danger and is handed none (the
    # baseline stays danger-blind); with retime off there is nothing to judge
    import hrdanger as hd

    def built(**kw):
        cfg = sim.RunConfig(n_init=20, **kw).resolve(sidewalk)
        model = None if cfg.cost == "length" else sim.load_danger_model(cfg.model)
        return sim.make_navigator(sidewalk, cfg, model)  # nothing grown or compiled yet

    judge = built(cost="danger", model="sm").retime_danger
    assert judge.timed and isinstance(judge.model, hd.TimedStochasticModel)
    assert judge.timed_cost.direct_only  # a plan's few segments: the direct kernel only
    timed = built(cost="danger", model="sm-timed")
    assert timed.retime_danger is timed.cost and timed.cost.timed
    assert built(cost="length").retime_danger is None
    off = built(cost="danger", model="sm", retime=False)
    assert off.retime_danger is None and not off.retime_plans


class Sideways(sim.StraightLineNavigator):
    """Commands 1 m/s across the sidewalk (+x) while its ``path()`` is the line to the goal
    (+y): which of the two the robot executes under latency tells a reactive navigator from a
    planner."""

    def __init__(self, goal, reactive: bool, delay: float = 0.0):
        super().__init__(goal, delay=delay)
        self.reactive = reactive

    def step(self, *args, **kwargs):
        super().step(*args, **kwargs)
        return np.array([1.0, 0.0])


@pytest.mark.parametrize("latency", [0.3, "measured"])
def test_under_latency_a_reactive_navigator_holds_its_command_a_planner_its_plan(sidewalk, latency):
    cfg = sim.RunConfig(start=(-2.0, -8.0), goal=(-2.0, 2.0), cost="length", time_limit=2.0)
    cfg = dataclasses.replace(cfg, latency=latency)
    delay = 0.15 if latency == "measured" else 0.0  # a call of 0.15 s: two ticks late
    react = sim.simulate(sidewalk, cfg, planner=Sideways((-2.0, 2.0), True, delay))
    plans = sim.simulate(sidewalk, cfg, planner=Sideways((-2.0, 2.0), False, delay))
    # the reactive one: 0.1 m a tick across, never along, from the first command on (before
    # the first call's command takes over the robot stands: a held zero command)
    steps = np.diff(react.xy, axis=0)
    moving = np.flatnonzero(np.linalg.norm(steps, axis=1) > 0)
    assert moving.size and np.all(react.plan_from[moving] >= 0)
    np.testing.assert_allclose(steps[moving], [[0.1, 0.0]] * moving.size, atol=1e-12)
    # the planner's robot follows its timed plan along y, never across
    np.testing.assert_allclose(np.diff(plans.xy, axis=0)[:, 0], 0.0, atol=1e-12)
    assert plans.xy[-1, 1] > plans.xy[0, 1] + 1.0


@pytest.mark.parametrize("planner", ["orca", "social-force"])
def test_a_reactive_baseline_under_a_measured_latency_still_avoids_a_person(sidewalk, planner):
    """The walker of ``Crossing`` meets the straight line to the goal. Under a measured
    latency the baselines act on their commands a tick late, and still steer round the walker
    (following their path() instead, they drove the straight line through the walker)."""
    cfg = sim.RunConfig(
        start=(0.5, -8.0), goal=(0.5, 2.0), planner=planner, time_limit=8.0, latency="measured"
    )
    result = planners.simulate(sidewalk, cfg, pedestrians=Crossing())
    straight = sim.simulate(
        sidewalk, cfg, planner=sim.StraightLineNavigator((0.5, 2.0)), pedestrians=Crossing()
    )

    def closest(r):
        return float(np.min(np.linalg.norm(r.ped_pose[:, 0, :2] - r.xy, axis=1)))

    assert np.max(np.abs(result.xy[:, 0] - 0.5)) > 0.05  # it left the line
    assert closest(result) > closest(straight) + 0.1
    assert result.metrics["latency_ticks_mean"] >= 1.0  # the latency was there
