"""The navigator: what a robot's control loop calls every tick, from perception to command.

A robot with its own perception calls, once per tick, ``step(t, robot_xy, humans_xytheta)``
with what it senses now and gets the velocity command ``(vx, vy)`` to hold until the next tick;
``set_goal`` gives it a new goal while it moves, ``path`` returns the plan it follows and
``reached`` says whether it has arrived. Every planner of the project implements this
:class:`NavigatorProtocol` (the RRTX :class:`Navigator` here, the baselines elsewhere), so the
simulation (:mod:`planner.sim.simulation`) has one code path from perception to command.

:class:`Navigator` is the RRTX one (method §8): a space-time RRTX graph rooted at the goal over
a window of ``horizon`` seconds that moves with the robot (nodes in its past are retired and
their storage reused, so it runs as long as the robot does), the sensed people blocking it and
re-costing it with their danger each tick, a few new samples per tick, the lazy queue
reduction, and the robot's command read off the plan by :func:`follow_plan`. No scene and no
dataset are involved. Times are on the caller's clock; the planner's states carry the time since
the navigator's *epoch* (the caller's time when it started), so a robot clock of any size keeps
full precision in the graph.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from planner.constants import GOAL_TOLERANCE, HORIZON, ROBOT_RADIUS, TICK, V_MAX
from planner.costs import CostModel
from planner.obstacles import Disc, Polygon, points_in_collision
from planner.rrtx import RRTX
from planner.rrtx.algorithm import MIN_BATCH, GrowthBatch
from planner.spaces import Euclidean2D, SpaceTime

__all__ = [
    "NavigatorProtocol",
    "Navigator",
    "follow_plan",
    "check_time",
    "check_xy",
    "check_humans",
    "check_velocities",
]


@runtime_checkable
class NavigatorProtocol(Protocol):
    """What the simulation loop drives; every planner of the project implements it.

    Attributes:
      reached: the current goal is reached (within the goal tolerance) at the last step.
    """

    reached: bool

    def step(
        self, t: float, robot_xy, humans_xytheta, obstacles=None, *, humans_velocity=None
    ) -> np.ndarray:
        """One tick: what the robot senses now -> the velocity command ``(vx, vy)`` for the
        next tick, ``|v| <= v_max``. ``humans_xytheta`` ``(H, 3)`` world poses;
        ``humans_velocity`` ``(H, 2)`` when the robot's tracker gives them; ``obstacles``: the
        static obstacles sensed now, when given."""

    def set_goal(self, goal_xy) -> None:
        """A new goal ``(x, y)``; the next step plans to it."""

    def path(self) -> np.ndarray:
        """``(k, 3)`` rows ``(x, y, t)`` of the current plan, ``t`` on the caller's clock;
        empty ``(0, 3)`` when there is no plan."""


# -- input checks: one-line errors naming the argument and its value ------------------------------
def _real_array(name: str, value) -> np.ndarray:
    """``value`` as a float array; complex, boolean, string or object input is refused (a
    complex heading would otherwise lose its imaginary part without a word)."""
    a = np.asarray(value)
    if a.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers; got {value!r} (dtype {a.dtype})")
    return a.astype(float)


def check_time(t, previous: float | None = None) -> float:
    """``t`` as a finite float, not before ``previous`` (time never goes backwards)."""
    if isinstance(t, bool) or not isinstance(t, int | float | np.integer | np.floating):
        raise ValueError(f"t must be a real number of seconds; got {t!r}")
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"t must be finite; got {t!r}")
    if previous is not None and t < previous:
        raise ValueError(f"t must not go backwards: got t={t!r} after t={previous!r}")
    return t


def check_xy(name: str, xy) -> np.ndarray:
    """A finite position ``(2,)``."""
    a = _real_array(name, xy)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be two finite numbers (x, y); got {xy!r}")
    return a


def check_humans(humans) -> np.ndarray:
    """People's poses as a finite ``(H, 3)`` array of ``(x, y, theta)`` rows (``H`` may be 0;
    an array of any other shape, an empty one included, is refused)."""
    a = _real_array("humans_xytheta", humans)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(
            f"humans_xytheta must be an (H, 3) array of (x, y, theta) rows; got shape "
            f"{a.shape}: {humans!r}"
        )
    bad = ~np.all(np.isfinite(a), axis=1)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"humans_xytheta must be finite; row {i} is {a[i].tolist()!r}")
    return a


def check_velocities(velocity, n: int) -> np.ndarray | None:
    """People's velocities ``(n, 2)``, finite, or ``None``."""
    if velocity is None:
        return None
    a = _real_array("humans_velocity", velocity)
    if a.shape != (n, 2):
        raise ValueError(
            f"humans_velocity must be an ({n}, 2) array (one row per person); got shape {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"humans_velocity must be finite; got {velocity!r}")
    return a


def follow_plan(plan: np.ndarray, t: float, robot_xy, dt: float, v_max: float) -> np.ndarray:
    """The velocity command ``(2,)`` that takes the robot from ``robot_xy`` to where the timed
    ``plan`` ``(k, 3)`` (rows ``(x, y, t)``) is at ``t + dt``, at most ``v_max``.

    The plan is piecewise linear in time and held at its ends (a plan that has arrived keeps
    the robot at its end; one that starts later keeps it at its start). A robot on its plan
    gets exactly the plan's motion; one off it (a plan computed earlier, executed late) heads
    for the plan's point at ``t + dt``, capped at ``v_max``. No plan: ``(0, 0)``."""
    plan = np.asarray(plan, dtype=float)
    robot_xy = np.asarray(robot_xy, dtype=float)
    if plan.shape[0] == 0:
        return np.zeros(2)
    tau = t + dt
    ts = plan[:, 2]
    target = np.array([np.interp(tau, ts, plan[:, 0]), np.interp(tau, ts, plan[:, 1])])
    v = (target - robot_xy) / dt
    speed = float(np.hypot(v[0], v[1]))
    if speed > v_max:
        v *= v_max / speed
    return v


def _obstacle_key(ob) -> tuple:
    """Geometry of a static obstacle, so that one seen again as a new object is the same."""
    if isinstance(ob, Disc):
        return ("disc", *ob.center.tolist(), ob.radius)
    return ("polygon", *np.asarray(ob.vertices).ravel().tolist())


#: Relative slack of the timed-danger test of :meth:`Navigator.retime` (float32 engine sums):
#: a retimed plan may carry ``plan (1 + 1e-6) + 1e-6`` of the plan's timed danger, no more.
TIMED_TOLERANCE = 1e-6


class Navigator:
    """RRTX in space-time (method §8) behind :class:`NavigatorProtocol`.

    Args:
      bounds: the workspace ``((x0, x1), (y0, y1))`` (m).
      obstacles: the static ``Disc`` / ``Polygon`` obstacles known beforehand (a map).
      goal: the first goal ``(x, y)``.
      cost: a :class:`~planner.costs.CostModel` (e.g. ``DangerCost(model)``); ``None``: length.
      nodes: the graph grown before the robot starts.
      seed: the sampler's seed.
      start: the robot's start ``(x, y)``; given, the graph is grown (and the danger kernels
        compiled) here, else at the first :meth:`step`, from where the robot is then.
      t0: the time of the start on the caller's clock (with ``start``).
      samples_per_tick: samples drawn each tick after the first.
      max_refill: when retirement into the past has left fewer than ``nodes`` live nodes, a
        tick also adds up to this many nodes (drawing at most four samples for each) to refill
        the graph: the window moves on by one second a second, so a graph of ``n`` nodes over
        ``horizon`` seconds loses about ``2 n / horizon`` nodes a second to the past.
      batch_ticks: insert a tick's samples and its refill as one batch (one engine call;
        the default) rather than one at a time as in the paper (:meth:`_grow_tick`).
      max_humans: the most people the robot can sense at once: the engine's kernels for every
        human bucket up to it are compiled before the robot starts (none inside a tick).
      tick: the control period (s): a step's command holds for ``tick`` seconds.
      horizon: the space-time window ahead of the robot (s).
      v_max, robot_radius, goal_tolerance, epsilon: as the planner's (method §8, §10).
      retime: execute the plan's geometry at ``v_max`` when that costs no more (:meth:`retime`,
        docs/rrtx.md choice 19); ``False`` follows the plan's own timing.
      retime_danger: a timed danger cost (``DangerCost(hd.load_models()["sm_timed"],
        timed=True)``) that judges *when* a retimed plan passes the sensed people: a faster
        plan is taken only if its timed danger is no higher than the plan's (:meth:`retime`).
        ``None``: the navigator's own ``cost`` when it is timed, else no such check (an
        untimed danger cannot see a change of timing).
      rrtx: further keyword arguments of :class:`~planner.rrtx.RRTX` (``rebuild_fraction``...).

    After a step: :attr:`reached`, :meth:`path`, and :attr:`planner` (the RRTX, for the viewer
    and tests: ``snapshot()``, ``n``).
    """

    def __init__(
        self,
        bounds: Sequence[Sequence[float]],
        obstacles: Iterable[Disc | Polygon] = (),
        goal: Sequence[float] = (0.0, 0.0),
        *,
        cost: CostModel | None = None,
        nodes: int = 2000,
        seed: int | None = 0,
        start: Sequence[float] | None = None,
        t0: float = 0.0,
        samples_per_tick: int = 5,
        max_refill: int = 15,
        batch_ticks: bool = True,
        max_humans: int = 16,
        tick: float = TICK,
        horizon: float = HORIZON,
        v_max: float = V_MAX,
        robot_radius: float = ROBOT_RADIUS,
        goal_tolerance: float = GOAL_TOLERANCE,
        epsilon: float = 0.05,
        retime: bool = True,
        retime_danger: CostModel | None = None,
        **rrtx,
    ):
        for name, value in (
            ("nodes", nodes),
            ("samples_per_tick", samples_per_tick),
            ("max_refill", max_refill),
        ):
            if not (isinstance(value, int | np.integer) and value >= 0):
                raise ValueError(f"{name} must be an integer >= 0; got {value!r}")
        if not (isinstance(max_humans, int | np.integer) and max_humans >= 0):
            raise ValueError(f"max_humans must be an integer >= 0; got {max_humans!r}")
        for name, value in (("tick", tick), ("goal_tolerance", goal_tolerance)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0; got {value!r}")
        self.space = SpaceTime(bounds, horizon=horizon, v_max=v_max)
        self.cost = cost
        self.nodes = int(nodes)
        self.seed = seed
        self.samples_per_tick = int(samples_per_tick)
        self.max_refill = int(max_refill)
        self.batch_ticks = bool(batch_ticks)
        self.max_humans = int(max_humans)
        self.tick = float(tick)
        self.v_max = float(v_max)
        self.robot_radius = float(robot_radius)
        self.goal_tolerance = float(goal_tolerance)
        self.epsilon = float(epsilon)
        self.retime_plans = bool(retime)
        if retime_danger is None and getattr(cost, "timed", False):
            retime_danger = cost
        if retime_danger is not None and not getattr(retime_danger, "timed", False):
            raise ValueError(
                "retime_danger must be a timed danger cost (DangerCost(model, timed=True)); got "
                f"{type(retime_danger).__name__}"
            )
        self.retime_danger = retime_danger
        #: ticks whose fastest admissible candidate was refused for its timed danger
        self.retime_refused = 0
        #: ticks whose executed plan was the retimed one (:meth:`retime`), and all plans
        self.retimed_ticks = 0
        self.planned_ticks = 0
        self._rrtx_kw = rrtx
        self._known = list(obstacles)  # the map: never removed by what the robot senses
        for ob in self._known:
            if not isinstance(ob, Disc | Polygon):
                raise ValueError(f"obstacles must be Disc or Polygon; got {ob!r}")
        self._sensed: dict[tuple, Disc | Polygon] = {}
        self.goal = self._check_goal(goal)
        self.reached = False
        self.planner: RRTX | None = None
        self._t: float | None = None  # the time of the last step
        self._epoch = 0.0  # the caller's time at the planner's time 0
        self._steps = 0
        self._plan = np.zeros((0, 3))
        self.grow_s = 0.0
        if start is not None:
            self._start(check_xy("start", start), check_time(t0))

    # -- set-up ---------------------------------------------------------------------------------
    def _start(self, xy: np.ndarray, t: float) -> None:
        """Root the graph at the goal with the robot at ``xy`` at time ``t``, compile the danger
        kernels for every human bucket, grow the graph."""
        planner = RRTX(
            self.space,
            start=xy,
            goal=self.goal,
            t_start=0.0,
            obstacles=self._known,
            cost=self.cost,
            epsilon=self.epsilon,
            seed=self.seed,
            robot_radius=self.robot_radius,
            **self._rrtx_kw,
        )
        self.warm_up()
        added, samples = 0, 0
        # samples that land in obstacles or connect to nothing are redrawn, at most 5x
        while added < self.nodes and samples < 5 * max(self.nodes, 1):
            batch = max(1, min(self.nodes - added, 500))
            added += planner.grow(batch)
            samples += batch
        self.planner = planner
        self._epoch = t
        self._t = t

    def warm_up(self) -> None:
        """Compile the cost's kernels for every human bucket up to ``max_humans`` (a cost
        without ``warm_up`` has nothing to compile)."""
        if self.max_humans <= 0:
            return
        for cost in {id(c): c for c in (self.cost, self.retime_danger) if c is not None}.values():
            warm = getattr(cost, "warm_up", None)
            if warm is not None:
                warm(self.max_humans)

    # -- the protocol -----------------------------------------------------------------------------
    def step(
        self, t: float, robot_xy, humans_xytheta, obstacles=None, *, humans_velocity=None
    ) -> np.ndarray:
        """One tick (see :class:`NavigatorProtocol`): the robot is at ``robot_xy`` at time
        ``t`` and senses ``humans_xytheta`` (and ``obstacles``, when given); returns the
        velocity command ``(2,)`` for the next ``tick`` seconds. Bad input raises
        ``ValueError`` naming the argument before anything changes."""
        t = check_time(t, self._t)
        xy = check_xy("robot_xy", robot_xy)
        humans = check_humans(humans_xytheta)
        velocity = check_velocities(humans_velocity, humans.shape[0])
        sensed = None if obstacles is None else self._check_obstacles(obstacles)
        if self.planner is None:
            self._start(xy, t)
        p = self.planner
        self._localise(xy, t)
        p.recede()  # the window moves on with the robot: the past is retired
        if sensed is not None:
            self._sense_obstacles(sensed)
        first = []
        meanwhile = None
        if self._steps > 0 and self.batch_ticks:
            # the tick's first growth batch is drawn, tested and costed while the engine
            # re-costs the graph for the new pedestrians; it joins the repaired tree below
            drawn = self.samples_per_tick + self._refill_wanted()

            def meanwhile():
                first.append(p.grow_start(drawn, min_batch=2))

        p.set_humans(humans, time=t - self._epoch, velocities=velocity, meanwhile=meanwhile)
        if self.retime_danger is not None and self.retime_danger is not self.cost:
            # the judge sees the same people at the same time as the planner's cost
            self.retime_danger.set_humans(humans, time=t - self._epoch)
        if self._steps > 0:
            self._grow_tick(first[0] if first else None)
        p.reduce()
        self._steps += 1
        path = p.path()
        if self.retime_plans:
            path = self.retime(path)
        self._plan = self._plan_on_clock(path)
        self.reached = bool(np.hypot(*(xy - self.goal)) <= self.goal_tolerance)
        if self.reached:
            return np.zeros(2)
        return follow_plan(self._plan, t, xy, self.tick, self.v_max)

    def set_goal(self, goal_xy) -> None:
        """A new goal ``(x, y)``: the graph is re-rooted there at once, keeping its nodes and
        edges (:meth:`planner.rrtx.RRTX.set_goal`), and the next step plans to it. A goal
        outside the bounds, in an obstacle or out of reach within the horizon is refused with
        a ``ValueError``, the navigator unchanged."""
        goal = self._check_goal(goal_xy, name="goal_xy")
        if self.planner is not None:
            self.planner.set_goal(goal)
            path = self.planner.path()
            if self.retime_plans:
                path = self.retime(path, goal)
            self._plan = self._plan_on_clock(path)
        self.goal = goal
        self.reached = False

    @property
    def graph_nodes(self) -> int:
        """The number of live nodes of the graph (0 before the first step)."""
        return 0 if self.planner is None else self.planner.n

    def path(self) -> np.ndarray:
        return self._plan.copy()

    def snapshot(self) -> dict:
        """The RRTX graph (:meth:`planner.rrtx.RRTX.snapshot`), for the viewer."""
        if self.planner is None:
            raise ValueError("snapshot: the navigator has no graph before its first step")
        return self.planner.snapshot()

    def retime(self, path: np.ndarray, goal=None) -> np.ndarray:
        """The planner's path ``(k, 3)`` (rows ``(x, y, t)``, planner clock, from the robot to a
        goal copy), or its geometry executed at ``v_max``, whichever the planner's own cost
        prefers (docs/rrtx.md choice 19).

        The path's distinct spatial vertices ``q_0 .. q_m`` (a wait merges into the move after
        it) are the candidates' vertices: the path's own polyline, and the shortest polyline
        through a subsequence of them whose new segments miss the obstacles and the people
        (:meth:`_shortcut`). A candidate reaches its vertices at ``v_max``,
        ``t_i = t_0 + sum_{j<i} |q_{j+1} - q_j| / v_max``, so it arrives at the goal at
        ``t_0 + L / v_max`` (``L`` its length) rather than at the goal copy on the graph's
        ``wait_step`` grid; it waits there until the copy's time, a wait that must be free
        and costs 0 (the copies wait into the root, the goal at the end of time, at cost 0:
        the goal is a line in time).

        Every segment (the path's and the candidates') is costed by
        :meth:`planner.rrtx.RRTX.move_costs` at its own times (obstacles, people, predicted
        people, the danger cost), in one batch. A candidate replaces the path when its cost
        ``sum d (1 + PDI)`` is finite and not above the path's, and its danger ``sum d PDI``
        is not above the path's either (no time bought with danger), and, with a timed judge
        (:attr:`retime_danger`), its timed danger over ``[t_0, t_copy]`` (its moves and its
        wait at the goal; :meth:`_timed_danger_start`) is not above the path's own beyond
        :data:`TIMED_TOLERANCE` (no earlier arrival where a person will then be: the untimed
        danger prices *where* the robot passes, not *when*); the cheapest wins. Else the path
        is returned, with its own timing: a plan whose timing keeps it out of a predicted
        encounter, or a shortcut past a person, is not taken.

        Why: the graph's nodes are random in space-time, so its edges run at random speeds
        below ``v_max`` (a free 12.5 m crossing's plan averaged 1.25 m/s) and the plan arrives
        at the first goal copy its nodes reach. With ``d = sqrt(|dq|^2 + (c_t dt)^2)`` the
        same geometry faster costs less (and an untimed danger's space-time PDI, which grows
        with ``max(L, v_ref dt)``, no more), so the planner's own objective prefers it."""
        p = self.planner
        goal = self.goal if goal is None else np.asarray(goal, dtype=float)
        if path.shape[0] < 2 or not np.array_equal(path[-1, :2], goal):
            return path
        xy = path[:, :2]
        q = xy[np.r_[True, np.any(xy[1:] != xy[:-1], axis=1)]]
        m = q.shape[0]
        if m < 2:
            return path  # the plan only waits (at the goal)
        t0, t_copy = path[0, 2], path[-1, 2]
        cands = [self._at_v_max(q, t0)]
        short = self._shortcut(q)
        if short.size < m:
            cands.append(self._at_v_max(q[short], t0))
        cands = [f for f in cands if f[-1, 2] < t_copy]  # else nothing is gained
        if not cands:
            return path
        # the path's segments, then each candidate's and its wait at the goal
        A = np.concatenate([path[:-1]] + [np.r_[f[:-1], f[-1:]] for f in cands])
        B = np.concatenate([path[1:]] + [np.r_[f[1:], path[-1:]] for f in cands])
        # the timed judge's engine call runs while move_costs tests and costs the moves
        timed_done = self._timed_danger_start(A, B)
        c = p.move_costs(A, B)
        danger = np.where(np.isfinite(c), c - self.space.distance(A, B), np.inf)
        timed = timed_done()
        k = path.shape[0] - 1
        best, best_cost, plan_danger = path, c[:k].sum(), danger[:k].sum()
        plan_timed = timed[:k].sum()
        refused = False
        at = k
        for f in cands:
            n = f.shape[0] - 1
            cost, wait, dang = c[at : at + n].sum(), c[at + n], danger[at : at + n].sum()
            # the whole span to the goal copy, the wait at the goal included: both plans
            # cover [t_0, t_copy], so their timed dangers are comparable
            when = timed[at : at + n + 1].sum()
            at += n + 1
            # no danger traded for time: d (1 + PDI) alone would let a faster plan through a
            # more dangerous place win on the time it saves
            if np.isfinite(cost) and np.isfinite(wait) and cost <= best_cost:
                if dang <= plan_danger:
                    # and no earlier arrival where a person will then be: the untimed danger
                    # above cannot see when the robot passes, the timed one does
                    if when <= plan_timed + TIMED_TOLERANCE * (1.0 + plan_timed):
                        best, best_cost = f, cost
                    else:
                        refused = True
        self.planned_ticks += 1
        self.retime_refused += refused and best is path
        self.retimed_ticks += best is not path
        return best

    def _timed_danger_start(self, A: np.ndarray, B: np.ndarray):
        """A function that returns the ``(k,)`` timed PDI of the space-time moves ``A[i] ->
        B[i]`` (``(k, 3)``, planner clock) under :attr:`retime_danger`: ``sum_s P(|p(t_s) -
        q_s| <= eps)`` over the move's space-time samples ``(q_s, t_s)``, each against the
        people predicted *at its time* (method §5b); zeros without a timed judge (the branch's
        untimed rule alone). The engine call starts now, and the function waits for it."""
        out = np.zeros(A.shape[0])
        if self.retime_danger is None:
            return lambda: out
        ok = np.isfinite(A[:, 2]) & np.isfinite(B[:, 2]) & (B[:, 2] >= A[:, 2])
        if not ok.any():
            return lambda: out
        pending = self.retime_danger.pdi_start(A[ok], B[ok])

        def done() -> np.ndarray:
            out[ok] = np.asarray(pending(), dtype=float)
            return out

        return done

    def _at_v_max(self, q: np.ndarray, t0: float) -> np.ndarray:
        """The polyline ``q`` ``(n, 2)`` timed at ``v_max`` from ``t0``: ``(n, 3)``."""
        step = np.hypot(*(q[1:] - q[:-1]).T)
        # a hair below v_max: times summed in floating point must not make a segment
        # infeasible (|dq| <= v_max dt) by an ulp
        dt = step / self.v_max * (1.0 + 1e-9)
        return np.c_[q, t0 + np.r_[0.0, np.cumsum(dt)]]

    def _shortcut(self, q: np.ndarray) -> np.ndarray:
        """Indices of the shortest polyline from ``q[0]`` to ``q[-1]`` through a subsequence
        of the vertices ``q`` ``(m, 2)`` whose every segment misses the obstacles and the
        people's rectangles (:meth:`planner.rrtx.RRTX.segments_free`, all ``m (m - 1) / 2``
        pairs in one batch): path smoothing over the plan's own vertices.
        ``D[j] = min_{i < j, free(i, j)} D[i] + |q_j - q_i|`` in vertex order (the plan's own
        segments are free, so ``D[m - 1]`` is at most the plan's length)."""
        m = q.shape[0]
        i, j = np.triu_indices(m, 1)
        free = np.zeros((m, m), dtype=bool)
        free[i, j] = self.planner.segments_free(q[i], q[j])
        free[np.arange(m - 1), np.arange(1, m)] = True  # the plan's segments, checked already
        dist = np.hypot(*(q[:, None, :] - q[None, :, :]).transpose(2, 0, 1))
        D = np.full(m, np.inf)
        prev = np.full(m, -1)
        D[0] = 0.0
        for b in range(1, m):
            via = np.where(free[:b, b], D[:b] + dist[:b, b], np.inf)
            prev[b] = int(np.argmin(via))
            D[b] = via[prev[b]]
        out = [m - 1]
        while out[-1] != 0:
            out.append(int(prev[out[-1]]))
        return np.array(out[::-1])

    # -- internals --------------------------------------------------------------------------------
    def _refill_wanted(self) -> int:
        """How many nodes a tick's growth refills: back to ``nodes`` live ones, at most
        ``max_refill``."""
        return max(0, min(self.max_refill, self.nodes - self.planner.n))

    def _grow_tick(self, first: GrowthBatch | None = None) -> None:
        """A tick's growth: ``samples_per_tick`` samples and a refill of up to ``max_refill``
        nodes towards ``nodes`` live ones, at most four samples per wanted node (a rejected
        sample costs a nearest query and a collision test: edges and costs come only with a
        parent).

        With ``batch_ticks`` (the default) the tick's samples and one sample per wanted node
        are drawn and inserted as one batch (``RRTX.grow(..., min_batch=2)``: one engine call
        for all their edges instead of one per sample), and only the shortfall of the refill
        is drawn again, in at most two more batches sized by the share of samples that became
        nodes; without it every sample goes one at a time as in the paper (docs/rrtx.md,
        choice 17). ``first``: the first batch, prepared already (:meth:`RRTX.grow_start`)."""
        p = self.planner
        want = self._refill_wanted()
        if not self.batch_ticks:
            p.grow(self.samples_per_tick, min_batch=MIN_BATCH)
            want = self._refill_wanted()
            added, budget = 0, 4 * want
            while added < want and budget > 0:
                batch = min(want - added, budget)
                added += p.grow(batch, min_batch=MIN_BATCH)
                budget -= batch
            return
        target = p.n + want  # the refill: back to `nodes` live nodes, at most max_refill more
        drawn = self.samples_per_tick + want
        added = p.grow(drawn, min_batch=2) if first is None else p.grow_finish(first)
        budget = 3 * want  # the first batch drew one sample per wanted node
        for _ in range(2):
            # the shortfall in at most two more batches (each has the engine's fixed cost),
            # sized by the share of the tick's samples that became nodes so far
            short = target - p.n
            if short <= 0 or budget <= 0:
                break
            k = min(budget, math.ceil(short * drawn / max(added, 1)))
            added += p.grow(k, min_batch=2)
            drawn += k
            budget -= k

    def _check_goal(self, goal, name: str = "goal") -> np.ndarray:
        q = check_xy(name, goal)
        if not bool(Euclidean2D.in_bounds(self.space, q)):
            raise ValueError(
                f"{name} {tuple(q.tolist())} is outside the bounds {self.space.bounds.tolist()}"
            )
        obstacles = self._known + list(self._sensed.values())
        if points_in_collision(q[None], obstacles, self.robot_radius)[0]:
            raise ValueError(
                f"{name} {tuple(q.tolist())} is inside an obstacle (inflated by robot_radius="
                f"{self.robot_radius})"
            )
        return q

    def _check_obstacles(self, obstacles) -> dict[tuple, Disc | Polygon]:
        out = {}
        for ob in obstacles:
            if not isinstance(ob, Disc | Polygon):
                raise ValueError(f"obstacles must be Disc or Polygon; got {ob!r}")
            out[_obstacle_key(ob)] = ob
        return out

    def _sense_obstacles(self, sensed: dict[tuple, Disc | Polygon]) -> None:
        """Obstacles that appeared join the planner (Alg 12), those that vanished leave it
        (Alg 11); the map's obstacles stay."""
        known = {_obstacle_key(ob) for ob in self._known}
        add = [ob for k, ob in sensed.items() if k not in self._sensed and k not in known]
        gone = [k for k in self._sensed if k not in sensed]
        remove = [self._sensed.pop(k) for k in gone]
        for ob in add:
            self._sensed[_obstacle_key(ob)] = ob
        if add or remove:
            self.planner.update_obstacles(add=add, remove=remove)

    def _localise(self, xy: np.ndarray, t: float) -> None:
        """Bring the planner's robot to ``xy`` at time ``t``: along its plan when the robot
        followed it (the planner's own interpolation, exact on its edges), else placed there."""
        p = self.planner
        dt = t - self._t
        if dt > 0:
            p.move_robot(dt)
        self._t = t
        # the planner's clock is the caller's since the epoch (a sum of steps drifts by ulps)
        p.robot_state[2] = t - self._epoch
        if np.hypot(*(p.robot_state[:2] - xy)) > 1e-6:
            # a robot that executed a retimed plan is ahead of the tree's timing: its old
            # target may lie behind it (still feasible thanks to the slack), so search anew
            p.place_robot(xy, t - self._epoch, retarget=self.retime_plans)

    def _plan_on_clock(self, path: np.ndarray) -> np.ndarray:
        """The planner's path ``(k, 3)`` with its times on the caller's clock."""
        if path.shape[0] == 0:
            return np.zeros((0, 3))
        out = np.array(path, dtype=float)
        out[:, 2] += self._epoch
        return out
