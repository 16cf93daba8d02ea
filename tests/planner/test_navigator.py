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


# -- retiming: the plan's geometry at v_max when it costs no more (docs/rrtx.md choice 19) ------
HOTEL_BOUNDS = ((-3.3, 4.4), (-10.3, 4.4))  # the Hotel map's extent, no obstacles, nobody


def drive_free(nav, start, ticks: int = 150, dt: float = 0.1):
    """Integrate the commands on an empty map; the time of arrival (``inf`` if none)."""
    xy = np.asarray(start, dtype=float)
    for k in range(ticks):
        v = nav.step(k * dt, xy, np.zeros((0, 3)))
        assert np.linalg.norm(v) <= nav.v_max * (1 + 1e-12)
        if nav.reached:
            return k * dt
        xy = xy + dt * v
    return np.inf


def test_a_free_crossing_takes_about_the_straight_line_time():
    # the Hotel crossing of the bench (12.5 m, 6.25 s at v_max) on an empty map, small graphs:
    # the graph's random node times make every edge slower than v_max; executed as planned
    # the crossing took 1.3x-2x the straight-line time, retimed it stays within 1.3x
    start, goal = (0.0, -9.0), (0.0, 3.5)
    straight = 12.5 / 2.0
    for seed in range(5):
        nav = Navigator(HOTEL_BOUNDS, [], goal, nodes=300, seed=seed, start=start)
        arrival = drive_free(nav, start)
        assert arrival <= 1.3 * straight, (seed, arrival)
        assert nav.retimed_ticks > 0


def test_the_shortcut_is_the_shortest_free_polyline_through_the_plan_vertices():
    # reference: SciPy's Dijkstra over the pairs (i < j) of vertices whose segment misses the
    # obstacles by the robot radius (segments_in_collision, brute force over every pair)
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    nav = make(nodes=200, cost=None)
    nav.step(0.0, START, np.zeros((0, 3)))
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = np.r_[[START], rng.uniform(0.5, 9.5, (6, 2)), [GOAL]]
        m = q.shape[0]
        i, j = np.triu_indices(m, 1)
        free = ~segments_in_collision(q[i], q[j], OBSTACLES, nav.robot_radius)
        free |= j == i + 1  # the plan's own segments count as free
        w = np.where(free, np.hypot(*(q[j] - q[i]).T), 0.0)
        graph = csr_matrix((w[free], (i[free], j[free])), shape=(m, m))
        want = dijkstra(graph, indices=0)[m - 1]
        got = q[nav._shortcut(q)]
        # a subsequence of the vertices from the first to the last, every new segment free
        idx = np.array([np.flatnonzero((q == v).all(axis=1))[0] for v in got])
        assert idx[0] == 0 and idx[-1] == m - 1 and np.all(np.diff(idx) > 0)
        free_got = ~segments_in_collision(got[:-1], got[1:], OBSTACLES, nav.robot_radius)
        assert np.all(free_got | (np.diff(idx) == 1))
        assert np.hypot(*np.diff(got, axis=0).T).sum() == pytest.approx(want, rel=1e-12)


def test_move_costs_of_the_graph_edges_are_their_stored_costs():
    nav = make(nodes=300)
    nav.step(0.0, START, walkers(0.0))
    snap = nav.snapshot()
    tail, head = snap["edges"].T
    states = snap["states"]
    ok = np.isfinite(states[head, 2])  # the waits into the root (the goal at t = inf) aside
    got = nav.planner.move_costs(states[tail[ok]], states[head[ok]])
    want = snap["edge_cost"][ok]
    assert np.isinf(want).any() and np.isfinite(want).any()  # people block some edges
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-12)
    # a move backwards in time or faster than v_max is no move
    a = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    b = np.array([[1.0, 1.0, 0.5], [4.0, 1.0, 2.0]])
    assert np.all(np.isinf(nav.planner.move_costs(a, b)))


def test_retiming_keeps_out_of_a_predicted_person():
    # a person walks along y = 0 at 1.5 m/s and crosses x = 0 at t = 2 s, where the straight
    # crossing at v_max from (0, -4) would be; the rrtx-cv planner predicts them for 3 s.
    # Reference: the robot disc against the person's rectangle sampled every 10 ms
    from planner.obstacles import HumanRect

    bounds = ((-5.0, 5.0), (-5.0, 5.0))
    start, goal = np.array([0.0, -4.0]), np.array([0.0, 4.0])
    person, vel = np.array([[-3.0, 0.0, 0.0]]), np.array([[1.5, 0.0]])

    def meets(plan):
        ts = np.arange(plan[0, 2], min(plan[-1, 2], 3.0), 0.01)
        for t in ts:
            xy = np.array([np.interp(t, plan[:, 2], plan[:, k]) for k in (0, 1)])
            rect = HumanRect([person[0, 0] + vel[0, 0] * t, 0.0, 0.0])
            if points_in_collision(xy[None], [rect], 0.2)[0]:
                return True
        return False

    nav = Navigator(bounds, [], goal, nodes=800, seed=0, start=start, predict_humans=3.0)
    nav.step(0.0, start, person, humans_velocity=vel)
    plan = nav.path()
    assert plan.shape[0] >= 2
    fast = nav._at_v_max(np.array([start, goal]), 0.0)
    assert meets(fast)  # the shortcut at v_max would meet the person: it is not taken
    assert not meets(plan)
    # nobody there: the same navigator takes the straight line at v_max
    free = Navigator(bounds, [], goal, nodes=800, seed=0, start=start, predict_humans=3.0)
    free.step(0.0, start, np.zeros((0, 3)), humans_velocity=np.zeros((0, 2)))
    np.testing.assert_allclose(free.path(), fast)


def test_retiming_buys_no_time_with_danger():
    # a person stands 0.6 m beside the straight line from (0, -4) to (0, 4); the hand-made
    # plan detours through (-1.5, 0), outside the danger's 1.5 m cutoff, at 1 m/s. With the
    # length cost the robot takes the straight shortcut at v_max; with the danger cost the
    # shortcut at v_max would cost less in all (the time it saves outweighs its danger), but
    # carries danger the plan does not: the robot keeps the detour, at v_max
    bounds = ((-5.0, 5.0), (-5.0, 5.0))
    start, goal = np.array([0.0, -4.0]), np.array([0.0, 4.0])
    person = np.array([[0.6, 0.0, 0.0]])
    side = np.hypot(1.5, 4.0)
    plan = np.array([[*start, 0.0], [-1.5, 0.0, side], [*goal, 2 * side]])
    length = Navigator(bounds, [], goal, nodes=200, seed=0, start=start)
    length.step(0.0, start, person)
    got = length.retime(plan)
    np.testing.assert_array_equal(got[:, :2], [start, goal])
    assert got[-1, 2] == pytest.approx(8.0 / 2.0)
    cost = RadialDangerCost(weight=0.01)
    nav = Navigator(bounds, [], goal, cost=cost, nodes=200, seed=0, start=start)
    nav.step(0.0, start, person)
    got = nav.retime(plan)
    np.testing.assert_array_equal(got[:, :2], plan[:, :2])
    np.testing.assert_allclose(np.diff(got[:, 2]), side / 2.0, rtol=1e-8)
    # the reference: d (1 + PDI) by hand, the PDI from the cost object itself
    cost.set_humans(person)
    assert np.all(cost.pdi(got[:-1, :2], got[1:, :2]) == 0.0)
    pdi = cost.pdi(start[None], goal[None])[0]
    straight = 8.0 * np.hypot(1.0, 0.5) * (1.0 + pdi)
    assert pdi > 0 and straight < 2 * side * np.hypot(1.0, 0.5)


def test_retiming_refuses_an_earlier_pass_where_a_person_will_then_be():
    # the plan runs the straight line (0, -4) -> (0, 4) at 1 m/s, so it crosses y = 0 at 4 s;
    # at v_max it would cross at 2 s. A person walking along y = 0 (heading +x) at the timed
    # SM's mean speed reaches x = 0 at `meet` s. The length cost (no danger) and the plan's
    # geometry leave only the timing to judge: with the timed judge the navigator keeps the
    # plan's timing when the person is there at 2 s, and retimes when they are there at 4 s.
    # Reference: hd.timed_path_danger_index summed over each timing's moves, in the person's
    # frame, as the independent account of which timing meets the person
    import hrdanger as hd
    from planner.costs import DangerCost

    model = hd.load_models()["sm_timed"]
    v = float(model.sm.v_ln)
    bounds = ((-5.0, 5.0), (-5.0, 5.0))
    start, goal = np.array([0.0, -4.0]), np.array([0.0, 4.0])
    plan = np.c_[np.linspace(0, 0, 9), np.linspace(-4.0, 4.0, 9), np.linspace(0.0, 8.0, 9)]

    def timed_danger(path, person):
        a, b = path[:-1], path[1:]
        shift = lambda p: p[:, :2] - person[:2]  # noqa: E731 (heading 0: a translation)
        pdi = hd.timed_path_danger_index(model, shift(a), shift(b), a[:, 2], b[:, 2], horizon=30.0)
        return float(np.sum(pdi))

    judge = DangerCost(model, timed=True, horizon=30.0, warm=False)  # only what the test runs
    # max_humans=0: nothing compiled up front, the one bucket this test needs at its call
    nav = Navigator(
        bounds, [], goal, nodes=100, seed=0, start=start, max_humans=0, retime_danger=judge
    )
    nav.step(0.0, start, np.zeros((0, 3)))
    at_v_max = np.abs(plan[:, 1] + 4.0) / nav.v_max  # the times of the same line at v_max
    for meet, keeps in ((2.0, True), (4.0, False)):
        person = np.array([-v * meet, 0.0, 0.0])
        nav.planner.set_humans(person[None], time=0.0)
        judge.set_humans(person[None], time=0.0)
        nav.retime_danger = judge
        got = nav.retime(plan)
        fast = np.r_[nav._at_v_max(plan[:, :2], 0.0), plan[-1:]]  # with its wait at the goal
        earlier, own = timed_danger(fast, person), timed_danger(plan, person)
        assert (earlier > own) == keeps, (meet, earlier, own)  # the premise, by the engine
        if keeps:
            np.testing.assert_array_equal(got, plan)  # the plan's own timing
        else:  # the same line at v_max (the polyline or its shortcut: one geometry)
            assert np.all(got[:, 0] == 0.0) and got[-1, 2] == pytest.approx(4.0)
            np.testing.assert_allclose(got[:, 2], np.abs(got[:, 1] + 4.0) / nav.v_max)
        # without the timed judge the length cost retimes in both cases
        nav.retime_danger = None
        assert nav.retime(plan)[-1, 2] == pytest.approx(at_v_max[-1])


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
        p._finish_batch = _counting(p._finish_batch, counts, "batch")  # a batch inserted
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
