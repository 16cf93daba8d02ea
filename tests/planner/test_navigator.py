"""The navigator of a robot with its own perception: hand-made walkers, no scene, no dataset.

Properties checked: the command never exceeds ``v_max``; a robot integrating its commands never
touches a static obstacle and reaches the goal; bad input is refused with an error naming the
argument and its value, and the navigator keeps its state (a following valid call works).
"""

import numpy as np
import pytest

from planner import Disc, Navigator, NavigatorProtocol, Polygon, RadialDangerCost
from planner.navigator import follow_plan
from planner.obstacles import points_in_collision, segments_in_collision

BOUNDS = ((0.0, 10.0), (0.0, 10.0))
OBSTACLES = [Disc((5.0, 5.0), 1.0), Polygon([(2.0, 6.5), (4.0, 6.5), (4.0, 7.0), (2.0, 7.0)])]
START, GOAL = np.array([1.0, 1.0]), np.array([9.0, 9.0])


def walkers(t: float) -> np.ndarray:
    """Three people crossing the box at 1.2 m/s (x, y, heading), bouncing off its walls."""
    base = np.array([[1.0, 8.0, 0.0], [8.0, 2.0, np.pi / 2], [3.0, 3.0, np.pi / 4]])
    out = base.copy()
    for i, (x, y, th) in enumerate(base):
        d = np.array([np.cos(th), np.sin(th)])
        s = (1.2 * t) % 16.0
        s = s if s <= 8.0 else 16.0 - s  # back and forth along 8 m
        out[i, :2] = np.clip(np.array([x, y]) + (s - 4.0) * d, 0.5, 9.5)
        out[i, 2] = th if (1.2 * t) % 16.0 <= 8.0 else th + np.pi
    return out


def make(**kw):
    kw.setdefault("cost", RadialDangerCost())
    kw.setdefault("nodes", 600)
    return Navigator(BOUNDS, OBSTACLES, GOAL, seed=1, start=START, **kw)


def drive(nav, ticks: int, dt: float = 0.1):
    """The robot integrates the navigator's commands; returns positions, commands, plans."""
    xy, cmds, plans = [START.copy()], [], []
    for k in range(ticks):
        t = k * dt
        v = nav.step(t, xy[-1], walkers(t))
        cmds.append(v)
        plans.append(nav.path())
        if nav.reached:
            break
        xy.append(xy[-1] + dt * v)
    return np.array(xy), np.array(cmds), plans


@pytest.fixture(scope="module")
def run():
    nav = make()
    return nav, *drive(nav, 200)


def test_the_protocol_is_implemented(run):
    nav = run[0]
    assert isinstance(nav, NavigatorProtocol)


def test_commands_obey_the_speed_limit_and_miss_the_obstacles(run):
    nav, xy, cmds, plans = run
    speed = np.linalg.norm(cmds, axis=1)
    assert speed.max() <= nav.v_max * (1 + 1e-12)
    assert not np.any(points_in_collision(xy, OBSTACLES, nav.robot_radius))
    # the straight motion between ticks too
    assert not np.any(segments_in_collision(xy[:-1], xy[1:], OBSTACLES, nav.robot_radius))
    assert nav.reached and np.linalg.norm(xy[-1] - GOAL) <= nav.goal_tolerance


def test_plans_start_at_the_robot_and_run_forward_in_time(run):
    nav, xy, cmds, plans = run
    checked = 0
    for k, plan in enumerate(plans):
        if len(plan) == 0:
            continue
        checked += 1
        np.testing.assert_allclose(plan[0, :2], xy[k], atol=1e-6)
        assert plan[0, 2] == pytest.approx(0.1 * k, abs=1e-9)
        assert np.all(np.diff(plan[:, 2]) > 0)
        steps = np.linalg.norm(np.diff(plan[:, :2], axis=0), axis=1)
        assert np.all(steps <= nav.v_max * np.diff(plan[:, 2]) + 1e-9)
    assert checked >= len(plans) // 2  # the loop saw plans: it cannot pass on none


def test_the_command_follows_the_plan(run):
    nav, xy, cmds, plans = run
    # a robot on its plan moves to the plan's point one tick later
    for k in range(0, len(cmds) - 1, 7):
        plan = plans[k]
        if len(plan):
            want = [np.interp(0.1 * (k + 1), plan[:, 2], plan[:, i]) for i in (0, 1)]
            np.testing.assert_allclose(xy[k] + 0.1 * cmds[k], want, atol=1e-9)


def test_follow_plan_by_hand():
    plan = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 2.0], [1.0, 1.0, 2.5]])
    # on the plan: exactly its motion (1 m/s along x, then 2 m/s along y)
    np.testing.assert_allclose(follow_plan(plan, 1.0, [0.0, 0.0], 0.1, 2.0), [1.0, 0.0])
    np.testing.assert_allclose(follow_plan(plan, 2.0, [1.0, 0.0], 0.1, 2.0), [0.0, 2.0])
    # past the end: held at the end; before the start: held at the start
    np.testing.assert_allclose(follow_plan(plan, 3.0, [1.0, 0.9], 0.1, 2.0), [0.0, 1.0])
    np.testing.assert_allclose(follow_plan(plan, 0.0, [0.0, 0.1], 0.1, 2.0), [0.0, -1.0])
    # off the plan and far: capped at v_max, towards the plan's point
    v = follow_plan(plan, 1.0, [0.1, 3.0], 0.1, 2.0)
    assert np.linalg.norm(v) == pytest.approx(2.0)
    np.testing.assert_allclose(v / 2.0, np.array([0.0, -3.0]) / 3.0, atol=1e-12)
    np.testing.assert_array_equal(follow_plan(np.zeros((0, 3)), 0.0, [1, 1], 0.1, 2.0), [0, 0])


def test_sensed_obstacles_join_and_leave_the_planner():
    nav = make(nodes=400, cost=None)
    wall = Polygon([(0.0, 4.0), (10.0, 4.0), (10.0, 4.3), (0.0, 4.3)])  # cuts the box
    nav.step(0.0, START, np.zeros((0, 3)), obstacles=[wall])
    assert nav.path().shape == (0, 3)  # the goal is cut off: the robot waits
    np.testing.assert_array_equal(nav.step(0.1, START, np.zeros((0, 3)), obstacles=[wall]), 0.0)
    # seen again as a new object: the same obstacle, nothing changes
    again = Polygon(wall.vertices.copy())
    nav.step(0.2, START, np.zeros((0, 3)), obstacles=[again])
    assert nav.path().shape == (0, 3)
    nav.step(0.3, START, np.zeros((0, 3)), obstacles=[])  # it vanished
    assert nav.path().shape[0] >= 2


BAD = [
    (dict(t=np.nan), "^t must be finite"),
    (dict(t="0.5"), "^t must be a real number"),
    (dict(t=-1.0), "^t must not go backwards: got t=-1.0"),
    (dict(robot_xy=[np.nan, 1.0]), r"^robot_xy must be two finite numbers .*nan"),
    (dict(robot_xy=[1.0, 2.0, 3.0]), r"^robot_xy must be two finite numbers"),
    (dict(humans=[[1.0, np.inf, 0.0]]), r"^humans_xytheta must be finite; row 0 is \[1.0, inf"),
    (dict(humans=[[1.0, 2.0, np.nan]]), r"^humans_xytheta must be finite; row 0"),
    (dict(humans=np.array([[1.0, 2.0, 1 + 2j]])), r"^humans_xytheta must hold real numbers"),
    (dict(humans=np.array([])), r"^humans_xytheta must be an \(H, 3\) array .* shape \(0,\)"),
    (dict(humans=np.zeros((2, 2))), r"^humans_xytheta must be an \(H, 3\) array .* \(2, 2\)"),
    (dict(humans_velocity=np.zeros((2, 2))), r"^humans_velocity must be an \(1, 2\) array"),
    (dict(obstacles=[(1.0, 2.0)]), "^obstacles must be Disc or Polygon; got"),
]


@pytest.mark.parametrize("bad, match", BAD, ids=[m for _, m in BAD])
def test_bad_input_names_the_argument_and_keeps_the_state(bad, match):
    nav = make(nodes=300)
    nav.step(0.0, START, walkers(0.0)[:1])
    before = nav.snapshot()
    plan = nav.path()
    args = dict(t=0.1, robot_xy=START, humans=walkers(0.1)[:1], humans_velocity=None)
    args.update(bad)
    obstacles = args.pop("obstacles", None)
    with pytest.raises(ValueError, match=match):
        nav.step(
            args["t"],
            args["robot_xy"],
            args["humans"],
            obstacles,
            humans_velocity=args["humans_velocity"],
        )
    after = nav.snapshot()
    for key in ("states", "lmc", "parent", "edges"):
        np.testing.assert_array_equal(after[key], before[key])
    np.testing.assert_array_equal(nav.path(), plan)
    v = nav.step(0.1, START, walkers(0.1)[:1])  # and a valid call works
    assert np.linalg.norm(v) <= nav.v_max + 1e-12


def test_bad_construction():
    with pytest.raises(ValueError, match="^goal .* inside an obstacle"):
        Navigator(BOUNDS, OBSTACLES, (5.0, 5.0), start=START)
    with pytest.raises(ValueError, match="^nodes must be an integer"):
        Navigator(BOUNDS, OBSTACLES, GOAL, nodes=-3)
    with pytest.raises(ValueError, match="^obstacles must be Disc or Polygon"):
        Navigator(BOUNDS, [(1, 2)], GOAL)


def test_without_a_start_the_first_step_grows_the_graph():
    nav = Navigator(BOUNDS, OBSTACLES, GOAL, nodes=300, seed=0)
    assert nav.planner is None
    v = nav.step(3.0, [1.0, 8.0], np.zeros((0, 3)))
    assert nav.planner.n >= 300 and np.linalg.norm(v) > 0
    plan = nav.path()
    assert plan[0, 2] == pytest.approx(3.0) and np.allclose(plan[0, :2], [1.0, 8.0])


def test_set_goal_mid_run_and_a_bad_goal_refused():
    nav = make(nodes=500)
    xy = START.copy()
    for k in range(15):
        xy = xy + 0.1 * nav.step(0.1 * k, xy, walkers(0.1 * k))
    with pytest.raises(ValueError, match=r"^goal_xy \(5.0, 5.0\) is inside an obstacle"):
        nav.set_goal((5.0, 5.0))
    with pytest.raises(ValueError, match=r"^goal_xy \(12.0, 5.0\) is outside the bounds"):
        nav.set_goal((12.0, 5.0))
    np.testing.assert_array_equal(nav.goal, GOAL)  # unchanged
    new = np.array([9.0, 1.0])
    nav.set_goal(new)
    for k in range(15, 200):
        v = nav.step(0.1 * k, xy, walkers(0.1 * k))
        assert np.linalg.norm(v) <= nav.v_max + 1e-12
        if nav.reached:
            break
        xy = xy + 0.1 * v
        assert not points_in_collision(xy[None], OBSTACLES, nav.robot_radius)[0]
    assert nav.reached and np.linalg.norm(xy - new) <= nav.goal_tolerance


def _counting(f, counts: dict, key: str):
    """``f`` counting its calls in ``counts[key]``."""

    def counted(*a):
        counts[key] += 1
        return f(*a)

    return counted


def test_a_tick_grows_in_one_batch_and_refills_the_graph():
    """choice 17: with ``batch_ticks`` a tick's samples and its refill are inserted as one
    batch (at most two more when the refill falls short), one at a time without it; in both
    modes the refill brings the graph up to ``nodes`` live nodes and holds it there while
    retirement into the past takes about 10 a tick (2 n / horizon per second, a 6 s window)."""
    for batch in (True, False):
        nav = make(nodes=300, batch_ticks=batch, horizon=6.0)
        p = nav.planner
        counts = {"batch": 0, "one": 0}
        p._grow_batch = _counting(p._grow_batch, counts, "batch")
        p._grow_one = _counting(p._grow_one, counts, "one")
        xy, live, rounds = START.copy(), [], []
        for k in range(60):
            before = dict(counts)
            xy = xy + 0.1 * nav.step(0.1 * k, xy, walkers(0.1 * k))
            live.append(nav.graph_nodes)
            rounds.append((counts["batch"] - before["batch"], counts["one"] - before["one"]))
        assert p.n_retired > 200  # the refill had work
        full = int(np.argmax(np.array(live) >= 300))  # refilled up to `nodes` ...
        # ... and kept there: without the refill the graph would lose ~10 nodes a tick
        assert live[full] >= 300 and np.median(live[full:]) >= 0.98 * 300
        rounds = np.array(rounds[1:])  # the first step does not grow
        if batch:  # one batch a tick, at most three when the refill falls short
            assert rounds[:, 0].min() >= 1 and rounds[:, 0].max() <= 3
            insertions = rounds.sum()  # (a last batch of one sample goes alone)
        else:
            assert rounds[:, 0].max() == 0 and rounds[:, 1].min() >= nav.samples_per_tick
            assert rounds.sum() > 3 * insertions  # each its own cost evaluation
