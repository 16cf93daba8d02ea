"""Social-navigation metrics of one simulated run (method §10).

The definitions follow SocNavBench (Biswas et al. 2022), SEAN 2.0 (Tsoi et al. 2022) and HuNavSim
(Perez-Higueras et al. 2023); where those benchmarks differ or leave a detail open, the choice made
here is stated in the function's docstring and in ``docs/simulation.md``.

Everything is plain NumPy on the recorded run: the robot trajectory sampled every tick, the
pedestrians' poses at the same instants (NaN where a pedestrian is not in the scene), the plan the
robot held at every tick and the planner's time per tick. The metric names are the keys of
``metrics.json`` written by ``hrnav simulate``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from planner.constants import GOAL_TOLERANCE, HUMAN_DEPTH, HUMAN_WIDTH, ROBOT_RADIUS

#: Hall's proxemic zones (centre-to-centre distance, m), method §10.
INTIMATE = 0.45
PERSONAL = 1.2
#: Speed under which the robot counts as not moving (m/s), method §10.
STOP_SPEED = 0.05
#: A pedestrian counts as "near the planned path" for side switches within this distance (m).
SIDE_NEAR = 2.0
#: Prediction horizon (s) over which a plan that ends early is held at its last point.
SIDE_HORIZON = 4.0
#: HuNavSim's proxemic bands of the intrusion shares (m, robot surface to person centre):
#: intimate [0, 0.45), personal [0.45, 1.2), social [1.2, 3.6).
INTRUSION_BANDS = {"intimate": (0.0, 0.45), "personal": (0.45, 1.2), "social": (1.2, 3.6)}
#: CrowdNav's discomfort distance (m, surface to surface) of the "frequency of being in danger".
DANGER_DISTANCE = 0.2

METRIC_NAMES = (
    "success",
    "time_to_goal",
    "path_length",
    "path_length_ratio",
    "min_clearance_center",
    "min_clearance_surface",
    "mean_clearance_surface",
    "collisions",
    "time_intimate",
    "time_personal",
    "time_not_moving",
    "heading_change",
    "path_irregularity",
    "jerk",
    "side_switches",
    "tick_ms_median",
    "tick_ms_p95",
    "tick_ms_max",
)

#: The metrics of the social-navigation benchmark besides :data:`METRIC_NAMES` (the field's
#: names, ``docs/simulation.md``); :func:`compute_metrics` returns them too.
BENCHMARK_METRIC_NAMES = (
    "collisions_robot_on_person",
    "collisions_person_on_robot",
    "min_distance",
    "intimate_intrusions",
    "personal_intrusions",
    "social_intrusions",
    "danger_frequency",
)

#: The metrics of a long run: goals, graph size, memory, planning time per minute, latency.
LONG_RUN_METRIC_NAMES = (
    "goals_reached",
    "graph_nodes_max",
    "rss_mb_max",
    "tick_ms_p95_per_minute",
    "tick_cpu_ms_p95_per_minute",
    "graph_nodes_per_minute",
    "rss_mb_per_minute",
    "humans_sensed_per_minute",
    "tick_ms_per_minute_at_equal_load",
    "tick_cpu_ms_per_minute_at_equal_load",
    "latency_ticks_mean",
    "ticks_late",
    "tick_compiles",
)


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def _as_trajectory(t: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if t.ndim != 1 or xy.shape != (t.shape[0], 2):
        raise ValueError(f"t must be (T,) and xy (T, 2); got t {t.shape}, xy {xy.shape}")
    if t.shape[0] < 1:
        raise ValueError("t must hold at least one sample; got 0")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xy))):
        raise ValueError("t and xy must be finite; got NaN or inf in the robot trajectory")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")
    return t, xy


def step_velocity(t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Velocity held over each interval ``[t_k, t_{k+1})``, forward differences; ``(T, 2)``.

    The last sample gets zero velocity (the run has ended there). This is the velocity written to
    ``trajectory.csv``: the robot moves at constant velocity between two ticks.
    """
    t, xy = _as_trajectory(t, xy)
    v = np.zeros_like(xy)
    if t.shape[0] > 1:
        v[:-1] = np.diff(xy, axis=0) / np.diff(t)[:, None]
    return v


def path_length(xy: np.ndarray) -> float:
    """Length of the polyline through the robot positions ``(T, 2)`` (m)."""
    xy = np.asarray(xy, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))


def heading_change(t: np.ndarray, xy: np.ndarray, stop_speed: float = STOP_SPEED) -> float:
    """Cumulative absolute heading change (rad) of the moving robot.

    The heading of interval k is the direction of its displacement; intervals slower than
    ``stop_speed`` have no heading and are skipped, so a stop and go on in the same direction adds
    nothing. Consecutive headings are compared wrapped to ``[-pi, pi)``.
    """
    t, xy = _as_trajectory(t, xy)
    d = np.diff(xy, axis=0)
    speed = np.linalg.norm(d, axis=1) / np.diff(t)
    moving = speed >= stop_speed
    if np.count_nonzero(moving) < 2:
        return 0.0
    heading = np.arctan2(d[moving, 1], d[moving, 0])
    return float(np.sum(np.abs(_wrap(np.diff(heading)))))


def path_irregularity(t: np.ndarray, xy: np.ndarray, stop_speed: float = STOP_SPEED) -> float:
    """Unnecessary turning per metre (rad/m), Guzzi et al. 2013 as used by SEAN and SocNavBench.

    ``(total rotation - minimal rotation) / path length``. For a holonomic robot the most direct
    path is the straight line to the goal, which needs no rotation, so this is
    ``heading_change / path_length`` (1/R on a circle of radius R). Zero for a robot that never
    moved.
    """
    length = path_length(xy)
    if length <= 0.0:
        return 0.0
    return heading_change(t, xy, stop_speed) / length


def mean_jerk(t: np.ndarray, xy: np.ndarray) -> float:
    """Mean magnitude of the robot's jerk (m/s^3), third finite differences of the positions.

    Needs uniform sampling (the simulation's 0.1 s); fewer than four samples give 0. The third
    difference is exact for a cubic, so ``x = j t^3 / 6`` gives exactly ``j``.
    """
    t, xy = _as_trajectory(t, xy)
    if t.shape[0] < 4:
        return 0.0
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=1e-9):
        raise ValueError("mean_jerk needs uniformly sampled t; got varying steps")
    j = np.diff(xy, n=3, axis=0) / dt[0] ** 3
    return float(np.mean(np.linalg.norm(j, axis=1)))


def rectangle_surface_distance(
    points: np.ndarray,
    poses: np.ndarray,
    robot_radius: float = ROBOT_RADIUS,
    length: float = HUMAN_DEPTH,
    width: float = HUMAN_WIDTH,
) -> np.ndarray:
    """Signed surface distance between a robot disc and oriented pedestrian rectangles (m).

    Args:
      points: robot centres ``(..., 2)``.
      poses: pedestrian poses ``(..., 3)`` = ``(x, y, theta)``, broadcast against ``points``.
      robot_radius: disc radius.
      length, width: rectangle sides along and across the walking direction ``theta``.

    Returns:
      ``(...)``: signed distance from the disc to the rectangle, negative when they overlap
      (a collision is ``<= 0``). Point-to-rectangle signed distance minus the radius.
    """
    points = np.asarray(points, dtype=float)
    poses = np.asarray(poses, dtype=float)
    dx = points[..., 0] - poses[..., 0]
    dy = points[..., 1] - poses[..., 1]
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    # Human frame of method §1: ln along theta, lt to the left.
    q_ln = c * dx + s * dy
    q_lt = -s * dx + c * dy
    ex = np.abs(q_ln) - 0.5 * length
    ey = np.abs(q_lt) - 0.5 * width
    outside = np.hypot(np.maximum(ex, 0.0), np.maximum(ey, 0.0))
    inside = np.minimum(np.maximum(ex, ey), 0.0)
    return outside + inside - robot_radius


def _interp_plan(plan: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Robot position ``(len(tau), 2)`` along a plan ``(N, 3)`` of ``(x, y, t)``, t increasing.

    Before the plan's first time the robot is at its first point, after the last at its last.
    """
    x = np.interp(tau, plan[:, 2], plan[:, 0])
    y = np.interp(tau, plan[:, 2], plan[:, 1])
    return np.stack([x, y], axis=-1)


def pass_side(
    plan: np.ndarray,
    t_now: float,
    ped_pose: np.ndarray,
    ped_velocity: np.ndarray,
    *,
    near: float = SIDE_NEAR,
    horizon: float = SIDE_HORIZON,
    step: float = 0.05,
) -> np.ndarray:
    """Side on which a plan passes each pedestrian: +1 left, -1 right, 0 none (method §10).

    The pedestrian is predicted at constant velocity from ``t_now``. In the pedestrian's frame
    (``ln`` along its heading, ``lt`` to its left) the robot's relative position sweeps an angle
    around the pedestrian while the plan is followed; the sign of the total swept angle is the
    homotopy class of the pass: counter-clockwise (+1) means the robot goes by on the pedestrian's
    left (head-on) or ahead of it when crossing from its right; clockwise (-1) the other side.
    A pedestrian counts only if it is "near the planned path": the closest approach is below
    ``near`` and still ahead (not at ``t_now``: a pedestrian already passed cannot switch side).

    Args:
      plan: ``(N, 3)`` rows ``(x, y, t)`` with absolute, non-decreasing times; a plan that ends
        before ``t_now + horizon`` is held at its last point (the robot waits at the goal).
      t_now: the tick's time (s), same clock as ``plan[:, 2]``.
      ped_pose: ``(P, 3)`` poses ``(x, y, theta)`` at ``t_now``.
      ped_velocity: ``(P, 2)`` velocities (m/s).

    Returns:
      ``(P,)`` int array of +1, -1, 0.
    """
    plan = np.asarray(plan, dtype=float)
    ped_pose = np.atleast_2d(np.asarray(ped_pose, dtype=float))
    ped_velocity = np.atleast_2d(np.asarray(ped_velocity, dtype=float))
    n_ped = ped_pose.shape[0]
    if plan.ndim != 2 or plan.shape[1] != 3 or plan.shape[0] < 1 or n_ped == 0:
        return np.zeros(n_ped, dtype=int)
    t_end = max(float(plan[-1, 2]), t_now + horizon)
    tau = np.arange(t_now, t_end + 0.5 * step, step)
    robot = _interp_plan(plan, tau)  # (S, 2)
    ped = ped_pose[:, None, :2] + ped_velocity[:, None, :] * (tau - t_now)[None, :, None]
    rel = robot[None] - ped  # (P, S, 2)
    c, s = np.cos(ped_pose[:, 2:3]), np.sin(ped_pose[:, 2:3])
    q_ln = c * rel[..., 0] + s * rel[..., 1]
    q_lt = -s * rel[..., 0] + c * rel[..., 1]
    dist = np.hypot(q_ln, q_lt)
    i_min = np.argmin(dist, axis=1)
    d_min = dist[np.arange(n_ped), i_min]
    swept = np.sum(_wrap(np.diff(np.arctan2(q_lt, q_ln), axis=1)), axis=1)
    side = np.sign(swept).astype(int)
    # A sweep below ~6 degrees is no pass at all (the plan runs alongside, far ahead or behind).
    valid = (d_min < near) & (i_min > 0) & (np.abs(swept) > 0.1)
    return np.where(valid, side, 0)


def count_side_switches(sides: np.ndarray) -> int:
    """Number of flips of the passing side over ticks, summed over pedestrians.

    Args:
      sides: ``(T, P)`` of +1 / -1 / 0 as returned by :func:`pass_side` per tick; a 0 (the
        pedestrian is not near the plan at that tick) keeps the last known side.
    """
    sides = np.asarray(sides, dtype=int)
    if sides.ndim != 2:
        raise ValueError(f"sides must be (T, P); got shape {sides.shape}")
    total = 0
    for column in sides.T:
        known = column[column != 0]
        total += int(np.count_nonzero(np.diff(known)))
    return total


def side_switches(
    plans: Sequence[np.ndarray],
    t: np.ndarray,
    ped_pose: np.ndarray,
    ped_velocity: np.ndarray,
    **kwargs,
) -> int:
    """Homotopy-class jitter of the plans: flips of :func:`pass_side` between ticks (method §10).

    Args:
      plans: one ``(N_k, 3)`` plan ``(x, y, t)`` per tick (absolute times; empty when none).
      t: ``(T,)`` tick times.
      ped_pose: ``(T, P, 3)``, NaN where the pedestrian is absent.
      ped_velocity: ``(T, P, 2)``.
    """
    ped_pose = np.asarray(ped_pose, dtype=float)
    ped_velocity = np.asarray(ped_velocity, dtype=float)
    n_t = len(plans)
    sides = np.zeros((n_t, ped_pose.shape[1]), dtype=int)
    for k in range(n_t):
        present = np.all(np.isfinite(ped_pose[k]), axis=1)
        if not np.any(present) or plans[k] is None or len(plans[k]) == 0:
            continue
        vel = np.nan_to_num(ped_velocity[k, present])
        sides[k, present] = pass_side(plans[k], float(t[k]), ped_pose[k, present], vel, **kwargs)
    return count_side_switches(sides)


def _interval_time(t: np.ndarray, mask: np.ndarray) -> float:
    """Time (s) of the intervals ``[t_k, t_{k+1})`` whose starting sample satisfies ``mask``."""
    return float(np.sum(np.diff(t) * mask[:-1]))


def _count_onsets(mask: np.ndarray) -> int:
    """Number of False -> True transitions (a True first sample counts as one)."""
    mask = np.asarray(mask, dtype=bool)
    return int(np.count_nonzero(mask[1:] & ~mask[:-1]) + (1 if mask.size and mask[0] else 0))


def contact_onsets(surface: np.ndarray) -> list[tuple[int, int]]:
    """``(tick, pedestrian)`` of every onset of contact: surface distance ``<= 0`` at the tick
    and ``> 0`` (or absent) at the one before; ``surface (T, P)``, ``inf`` where absent."""
    contact = np.asarray(surface) <= 0.0
    before = np.zeros_like(contact)
    before[1:] = contact[:-1]
    ks, ps = np.nonzero(contact & ~before)
    return list(zip(ks.tolist(), ps.tolist()))


def attribute_collisions(
    t: np.ndarray, xy: np.ndarray, ped_pose: np.ndarray, surface: np.ndarray
) -> tuple[int, int]:
    """Contact onsets split as ``(robot_on_person, person_on_robot)`` (SEAN 2.0, HuNavSim).

    For an onset at tick ``k`` with pedestrian ``p``, ``n`` is the unit vector from the robot
    to the person at tick ``k - 1``; the robot's closing speed is ``a_r = (xy_k - xy_{k-1}) . n
    / dt`` and the person's ``a_p = -(x^p_k - x^p_{k-1}) . n / dt``. The contact is the robot's
    when it was closing in (``a_r > 0``) at least as fast as the person (``a_r >= a_p``), the
    person's otherwise: a robot standing still is never the one that collides, and of two
    agents walking into each other the faster one is. An onset at the first tick, or the tick
    a person appears, is the person's (the robot had not moved towards them). Every onset is
    counted once, on one side: the two counts add up to ``collisions``.
    """
    robot = person = 0
    for k, p in contact_onsets(surface):
        prev = ped_pose[k - 1, p, :2] if k > 0 else np.full(2, np.nan)
        if k == 0 or not np.all(np.isfinite(prev)):
            person += 1
            continue
        dt = float(t[k] - t[k - 1])
        d = prev - xy[k - 1]
        n = d / max(float(np.linalg.norm(d)), 1e-12)
        a_r = float(np.dot(xy[k] - xy[k - 1], n)) / dt
        a_p = -float(np.dot(ped_pose[k, p, :2] - prev, n)) / dt
        if a_r > 0.0 and a_r >= a_p:
            robot += 1
        else:
            person += 1
    return robot, person


def _none_if_nan(x: float) -> float | None:
    return None if (x is None or not math.isfinite(x)) else float(x)


def _minute_of(t: np.ndarray) -> np.ndarray:
    """``(T,)`` the simulated minute of each tick time ``t (T,)``, ``T > 0``: minute ``m`` is
    ``(60 m, 60 (m + 1)]`` s from ``t[0]``, the first also holding ``t[0]``."""
    return np.maximum(np.ceil((t - t[0]) / 60.0 - 1e-9) - 1, 0).astype(int)


def per_minute(t: np.ndarray, values: np.ndarray, reduce) -> list[float | None]:
    """``reduce`` of ``values`` over each simulated minute ``(60 m, 60 (m + 1)]`` of ``t``
    from its start (the first minute also holds ``t[0]``; NaN values left out; ``None`` for a
    minute without values), one entry per minute begun: a 600 s run has ten minutes of 600
    ticks each (the first 601), not an eleventh holding its last tick alone."""
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    if t.size == 0:
        return []
    minute = _minute_of(t)
    out: list[float | None] = []
    for m in range(int(minute.max()) + 1):
        v = values[(minute == m) & np.isfinite(values)]
        out.append(float(reduce(v)) if v.size else None)
    return out


def per_minute_at_equal_load(
    t: np.ndarray, tick_ms: np.ndarray, people: np.ndarray
) -> list[float | None] | None:
    """Each simulated minute's typical planning time with the load held equal: what a tick
    time that grows over the minutes owes to the planner rather than to the crowd.

    The two-way fixed-effects fit ``log tick_i = alpha_m(i) + gamma_c(i)`` (least squares over
    the ticks with a finite, positive time; ``m`` the tick's minute as in :func:`per_minute`,
    ``c`` the number of people it sensed) gives each minute ``exp(alpha_m + gamma_ref)``: the
    geometric-mean tick of that minute, had every one of its ticks sensed the run's most
    frequent count ``ref``. Where every minute sees the same mix of counts the minutes compare
    as their own geometric means; where the counts change, a minute's level is compared through
    the counts it shares with the others.

    Returns one entry per minute begun (``None`` for a minute without ticks), or ``None`` when
    the minutes are not comparable: some minute shares no people count, directly or through
    other minutes, with the rest (the fit has no unique solution)."""
    t = np.asarray(t, dtype=float)
    ms = np.asarray(tick_ms, dtype=float)
    people = np.asarray(people)
    if not (t.shape == ms.shape == people.shape):
        raise ValueError(
            f"t, tick_ms and people must have the same shape, got {t.shape}, {ms.shape} and "
            f"{people.shape}"
        )
    if t.size == 0:
        return []
    minute = _minute_of(t)
    n_minutes = int(minute.max()) + 1
    use = np.isfinite(ms) & (ms > 0)
    if not np.any(use):
        return [None] * n_minutes
    minute, count, y = minute[use], people[use].astype(int), np.log(ms[use])
    minutes, m_idx = np.unique(minute, return_inverse=True)
    counts, c_idx, c_n = np.unique(count, return_inverse=True, return_counts=True)
    ref = int(np.argmax(c_n))
    # The least squares over the ticks is that over the (minute, count) cells, each its ticks'
    # mean log time weighted by the root of its tick count (the spread within a cell is
    # orthogonal to the model): a few hundred rows however long the run, not one per tick.
    cell, cell_idx, cell_n = np.unique(
        m_idx * counts.size + c_idx, return_inverse=True, return_counts=True
    )
    y_cell = np.bincount(cell_idx, weights=y) / cell_n
    cm, cc = cell // counts.size, cell % counts.size
    # columns: one per minute with ticks, one per count but the reference
    x = np.zeros((cell.size, minutes.size + counts.size - 1))
    x[np.arange(cell.size), cm] = 1.0
    other = cc != ref
    x[np.flatnonzero(other), minutes.size + cc[other] - (cc[other] > ref)] = 1.0
    w = np.sqrt(cell_n)
    coef, _, rank, _ = np.linalg.lstsq(x * w[:, None], y_cell * w, rcond=None)
    if rank < x.shape[1]:
        return None
    out: list[float | None] = [None] * n_minutes
    for m, a in zip(minutes.tolist(), coef[: minutes.size]):
        out[m] = float(np.exp(a))
    return out


def long_run_metrics(
    t: np.ndarray,
    tick_ms: np.ndarray,
    *,
    goals_reached: int = 0,
    graph_nodes: np.ndarray | None = None,
    rss_mb: np.ndarray | None = None,
    rss_peak_mb: float | None = None,
    latency_ticks: np.ndarray | None = None,
    tick_compiles: np.ndarray | None = None,
    tick_cpu_ms: np.ndarray | None = None,
    humans_sensed: np.ndarray | None = None,
    dt: float = 0.1,
) -> dict[str, object]:
    """The metrics of :data:`LONG_RUN_METRIC_NAMES` (``docs/simulation.md``).

    Args:
      t: ``(T,)`` tick times (s from the start of the run).
      tick_ms: ``(T,)`` planning time of each tick (ms; NaN at ticks where the planner was busy
        with an earlier call, in latency mode).
      goals_reached: arrivals at a goal (each visit of a patrol counts).
      graph_nodes: ``(T,)`` live nodes of the planner's graph after each tick (``None``: a
        planner without a graph).
      rss_mb: ``(T,)`` resident memory of the process after each tick (MB, NaN where not
        sampled): ``rss_mb_per_minute`` holds each minute's largest sample.
      rss_peak_mb: the process's peak resident memory at the end of the run (``ru_maxrss``):
        ``rss_mb_max`` (the largest sample without it).
      latency_ticks: per planning call, the ticks until its plan took over (0: at once).
      tick_compiles: ``(T,)`` XLA compilations inside each tick's planning call.
      tick_cpu_ms: ``(T,)`` process CPU time of each tick's planning call (ms, every thread,
        XLA's included; NaN as ``tick_ms``): on a shared machine it counts this process only.
      humans_sensed: ``(T,)`` people the robot sensed at each tick: ``humans_sensed_per_minute``
        holds each minute's mean (a tick time that grows with the minutes may be the crowd's),
        and ``tick_ms_per_minute_at_equal_load`` / ``tick_cpu_ms_per_minute_at_equal_load``
        each minute's typical tick with that count held equal
        (:func:`per_minute_at_equal_load`; ``None`` without the counts).
      dt: the tick (s): a planning call longer than it ran late.
    """
    ms = np.asarray(tick_ms, dtype=float)
    planned = np.isfinite(ms)
    out: dict[str, object] = {
        "goals_reached": int(goals_reached),
        "graph_nodes_max": None,
        "rss_mb_max": None,
        "tick_ms_p95_per_minute": per_minute(t, ms, lambda v: np.percentile(v, 95)),
        "tick_cpu_ms_p95_per_minute": None
        if tick_cpu_ms is None
        else per_minute(t, tick_cpu_ms, lambda v: np.percentile(v, 95)),
        "graph_nodes_per_minute": None,
        "rss_mb_per_minute": None,
        "humans_sensed_per_minute": None
        if humans_sensed is None
        else per_minute(t, humans_sensed, np.mean),
        "tick_ms_per_minute_at_equal_load": None
        if humans_sensed is None
        else per_minute_at_equal_load(t, ms, humans_sensed),
        "tick_cpu_ms_per_minute_at_equal_load": None
        if humans_sensed is None or tick_cpu_ms is None
        else per_minute_at_equal_load(t, tick_cpu_ms, humans_sensed),
        "latency_ticks_mean": 0.0,
        "ticks_late": int(np.count_nonzero(ms[planned] > 1e3 * dt)),
        "tick_compiles": 0 if tick_compiles is None else int(np.sum(tick_compiles)),
    }
    if graph_nodes is not None and len(graph_nodes):
        nodes = np.asarray(graph_nodes, dtype=float)
        out["graph_nodes_max"] = int(np.max(nodes))
        out["graph_nodes_per_minute"] = [
            None if v is None else int(v) for v in per_minute(t, nodes, np.max)
        ]
    if rss_mb is not None and np.any(np.isfinite(rss_mb)):
        rss = np.asarray(rss_mb, dtype=float)
        out["rss_mb_max"] = float(np.nanmax(rss))
        out["rss_mb_per_minute"] = per_minute(t, rss, np.max)
    if rss_peak_mb is not None:
        out["rss_mb_max"] = float(rss_peak_mb)
    if latency_ticks is not None and len(latency_ticks):
        out["latency_ticks_mean"] = float(np.mean(latency_ticks))
    return out


def compute_metrics(
    t: np.ndarray,
    xy: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    *,
    ped_pose: np.ndarray | None = None,
    ped_velocity: np.ndarray | None = None,
    plans: Sequence[np.ndarray] | None = None,
    tick_ms: np.ndarray | None = None,
    success: bool | None = None,
    robot_radius: float = ROBOT_RADIUS,
    goal_tolerance: float = GOAL_TOLERANCE,
    goals: np.ndarray | None = None,
    goal_index: np.ndarray | None = None,
) -> dict[str, float | int | bool | None]:
    """All metrics of method §10 for one run, keyed by :data:`METRIC_NAMES`.

    Args:
      t: ``(T,)`` sample times (s, from 0 at the start of the run), uniform for ``jerk``.
      xy: ``(T, 2)`` robot positions.
      start, goal: ``(2,)``; ``path_length_ratio`` is relative to ``|goal - start|``.
      goals, goal_index: a run through several goals: ``goals`` ``(G, 2)`` in the order
        visited and ``goal_index`` ``(T,)`` the goal driven to at each tick. Then ``goal`` is
        the last goal of the run, ``time_to_goal`` the first arrival there after the robot set
        off for it, ``path_length_ratio`` relative to the straight legs from the start through
        the goals driven to, and ``time_not_moving`` measures from the current goal.
      ped_pose: ``(T, P, 3)`` pedestrian poses at the same instants, NaN where absent. Every
        pedestrian in the scene counts (ground truth), not only the sensed ones.
      ped_velocity: ``(T, P, 2)``, for ``side_switches`` (zero if omitted).
      plans: per tick the plan ``(N_k, 3)`` ``(x, y, t)`` on the clock of ``t``.
      tick_ms: planner time per tick (ms).
      success: whether the run ended at the goal; by default, whether the last sample is within
        ``goal_tolerance`` of the goal.

    The benchmark's metrics (:data:`BENCHMARK_METRIC_NAMES`) follow: ``collisions`` split by
    :func:`attribute_collisions`; ``min_distance`` the least surface distance (as
    ``min_clearance_surface``); ``intimate/personal/social_intrusions`` the share of the run's
    time with the nearest person's centre within HuNavSim's bands of the robot's surface
    (:data:`INTRUSION_BANDS`); ``danger_frequency`` CrowdNav's share of the time with a surface
    distance under 0.2 m.

    Returns:
      A dict of plain Python values; a metric without data (no pedestrian ever present, the goal
      not reached for ``time_to_goal``, no ticks) is ``None``. Zones, clearances and collisions
      use every pedestrian present. Times in zones integrate the intervals ``[t_k, t_{k+1})`` by
      the state at their start. ``collisions`` counts onsets of contact (surface distance <= 0)
      per pedestrian. ``time_not_moving`` counts intervals slower than 0.05 m/s while farther
      than ``goal_tolerance`` from the goal.
    """
    t, xy = _as_trajectory(t, xy)
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    n_t = t.shape[0]
    if goals is None or goal_index is None:
        goals = goal[None]
        goal_index = np.zeros(n_t, dtype=int)
    goals = np.asarray(goals, dtype=float).reshape(-1, 2)
    goal_index = np.asarray(goal_index, dtype=int)
    if goal_index.shape != (n_t,) or goal_index.min() < 0 or goal_index.max() >= len(goals):
        raise ValueError(f"goal_index must be (T={n_t},) indices into goals; got {goal_index!r}")
    current = goals[goal_index]
    dist_goal = np.linalg.norm(xy - current, axis=1)
    if success is None:
        success = bool(np.linalg.norm(xy[-1] - goal) <= goal_tolerance)
    last = goal_index == goal_index[-1]
    at_last = np.nonzero(last & (np.linalg.norm(xy - goal, axis=1) <= goal_tolerance))[0]
    time_to_goal = float(t[at_last[0]] - t[0]) if (success and at_last.size) else None

    length = path_length(xy)
    legs = np.concatenate([start[None], goals[: goal_index.max() + 1]])
    straight = float(np.sum(np.linalg.norm(np.diff(legs, axis=0), axis=1)))
    ratio = length / straight if straight > 0 else None

    speed = np.linalg.norm(step_velocity(t, xy), axis=1)
    not_moving = (speed < STOP_SPEED) & (dist_goal > goal_tolerance)

    out: dict[str, float | int | bool | None] = {
        "success": bool(success),
        "time_to_goal": time_to_goal,
        "path_length": length,
        "path_length_ratio": ratio,
        "min_clearance_center": None,
        "min_clearance_surface": None,
        "mean_clearance_surface": None,
        "collisions": 0,
        "time_intimate": 0.0,
        "time_personal": 0.0,
        "time_not_moving": _interval_time(t, not_moving),
        "heading_change": heading_change(t, xy),
        "path_irregularity": path_irregularity(t, xy),
        "jerk": mean_jerk(t, xy),
        "side_switches": 0,
        "tick_ms_median": None,
        "tick_ms_p95": None,
        "tick_ms_max": None,
        "collisions_robot_on_person": 0,
        "collisions_person_on_robot": 0,
        "min_distance": None,
        "intimate_intrusions": 0.0,
        "personal_intrusions": 0.0,
        "social_intrusions": 0.0,
        "danger_frequency": 0.0,
    }
    duration = float(t[-1] - t[0])

    if ped_pose is not None:
        ped_pose = np.asarray(ped_pose, dtype=float)
        if ped_pose.ndim != 3 or ped_pose.shape[0] != n_t or ped_pose.shape[2] != 3:
            raise ValueError(f"ped_pose must be (T={n_t}, P, 3); got {ped_pose.shape}")
        present = np.all(np.isfinite(ped_pose), axis=2)  # (T, P)
        if np.any(present):
            gap = np.linalg.norm(ped_pose[..., :2] - xy[:, None], axis=2)
            centre = np.where(present, gap, np.inf)
            surface = np.where(
                present,
                rectangle_surface_distance(
                    xy[:, None], np.nan_to_num(ped_pose), robot_radius=robot_radius
                ),
                np.inf,
            )
            min_centre = centre.min(axis=1)
            min_surface = surface.min(axis=1)
            any_present = np.any(present, axis=1)
            out["min_clearance_center"] = float(min_centre.min())
            out["min_clearance_surface"] = float(min_surface.min())
            out["mean_clearance_surface"] = float(np.mean(min_surface[any_present]))
            contact = surface <= 0.0
            out["collisions"] = sum(_count_onsets(contact[:, p]) for p in range(contact.shape[1]))
            out["time_intimate"] = _interval_time(t, min_centre < INTIMATE)
            out["time_personal"] = _interval_time(t, min_centre < PERSONAL)
            robot_on, person_on = attribute_collisions(t, xy, ped_pose, surface)
            out["collisions_robot_on_person"] = robot_on
            out["collisions_person_on_robot"] = person_on
            out["min_distance"] = out["min_clearance_surface"]
            if duration > 0:
                # HuNavSim: the nearest person's centre from the robot's surface, in bands
                gap_surface = min_centre - robot_radius
                for band, (lo, hi) in INTRUSION_BANDS.items():
                    inside = (gap_surface >= lo) & (gap_surface < hi)
                    out[f"{band}_intrusions"] = _interval_time(t, inside) / duration
                out["danger_frequency"] = (
                    _interval_time(t, min_surface < DANGER_DISTANCE) / duration
                )
            if plans is not None:
                vel = (
                    np.zeros(ped_pose.shape[:2] + (2,))
                    if ped_velocity is None
                    else np.asarray(ped_velocity, dtype=float)
                )
                out["side_switches"] = side_switches(plans, t, ped_pose, vel)

    if tick_ms is not None and np.any(np.isfinite(tick_ms)):
        ms = np.asarray(tick_ms, dtype=float)
        ms = ms[np.isfinite(ms)]  # (latency mode: NaN while the planner was busy)
        out["tick_ms_median"] = float(np.median(ms))
        out["tick_ms_p95"] = float(np.percentile(ms, 95))
        out["tick_ms_max"] = float(np.max(ms))
    for key in ("time_to_goal", "path_length_ratio"):
        out[key] = _none_if_nan(out[key]) if out[key] is not None else None
    return out
