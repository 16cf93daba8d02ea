"""The simulation of method §10: a robot navigating with RRTX among the people of a scene.

One run, every ``dt`` = 0.1 s of simulated time (a *tick*):

1. the people present are read from a :class:`~planner.sim.pedestrians.Pedestrians` (ground
   truth, for the metrics; the scene's crowd replayed by default); the robot senses those whose
   centre is within 4 m (and, with ``discover_obstacles``, the static obstacles within 4 m,
   which it then remembers);
2. the navigator (:class:`~planner.navigator.NavigatorProtocol`; the RRTX one by default) is
   given what the robot senses and returns a velocity command; the time of this call is the
   planning time of the tick (method §13);
3. the robot moves by the command for ``dt`` (at most 2 m/s) and the people step. The run ends
   when the robot is within 0.2 m of its last goal, collides with a static obstacle, or reaches
   the time limit; a goal reached with more to come (``goals``, ``patrol``) hands the next one
   to the navigator (``set_goal``). Without a path the robot waits where it is, and the run
   reports the time it spent without one: an unreachable goal never crashes a run.

**Planning latency** (``latency``): with 0 (the default) the command of a tick comes from the
plan computed at that tick, as if planning took no time. With ``"measured"`` the robot keeps
executing the plan it has while the planner computes, and the new plan takes over only once
the measured planning time has elapsed in simulated time, rounded up to whole ticks (at least
one); the planner is called again when it is free, with what the robot senses then. A number
of seconds instead of ``"measured"`` is a fixed latency (reproducible).

The RRTX graph is grown, and every danger kernel the run can need compiled, before the start
(``n_init`` nodes). Time: ``t`` counts from 0 at the start of the run (the navigator's clock);
the scene clock at tick k is ``t0 + k dt``. Positions are in the scene's world frame.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import resource
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import jax
import numpy as np

import hrdanger as hd
from hrdanger import timed as hd_timed
from planner.constants import GOAL_TOLERANCE, HORIZON, ROBOT_RADIUS, SENSOR_RADIUS, TICK, V_MAX
from planner.costs import DangerCost
from planner.navigator import Navigator, NavigatorProtocol, follow_plan
from planner.obstacles import Disc
from planner.sim import metrics as metrics_mod
from planner.sim.pedestrians import (
    PEDESTRIAN_MODES,
    Pedestrians,
    ReplayPedestrians,
    make_pedestrians,
)
from planner.sim.scenes import Scene, polygon_signed_distance

COSTS = ("danger", "length")
#: The motion models of the danger cost: ``gmm`` sums the GMM's conditional box probabilities on
#: the SM/GMR scale; ``gmm-line`` is the paper's line integral of its density, ``gmm-box`` the
#: box masses themselves (:attr:`hrdanger.GMM.pdi`); ``sm-timed`` the SM in time (method §5b).
MODELS = ("sm", "gmr", "gmm", "gmm-line", "gmm-box", "sm-timed")
#: How a space-time edge's danger is sampled (``hrdanger.timed.SAMPLINGS``): along its
#: space-time length (default) or its spatial projection only (the paper).
SAMPLINGS = hd_timed.SAMPLINGS
OUTCOMES = ("goal", "collision", "time_limit")
LATENCY_MODES = ("measured",)


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One run (method §10). ``None`` start, goal, t0 and time_limit take the scene's defaults.

    Attributes:
      cost: ``"danger"`` (length times 1 + PDI, method §7) or ``"length"`` (the baseline).
      model: the motion model of the danger cost, one of :data:`MODELS` (``"sm-timed"``: the
        calibrated SM in time, the timed danger of method §5b).
      sampling: how the untimed models sample a space-time edge, ``"spacetime"`` (default,
        method §5b) or ``"spatial"`` (the paper's); the timed model samples in space-time.
      seed: RRTX sampling seed.
      n_init: nodes grown before the robot starts.
      samples_per_tick: samples drawn each tick while the robot moves.
      horizon: the space-time window ahead of the robot (method §8).
      epsilon: RRTX epsilon-consistency.
      goals: the goals visited in order (``goal`` is then the first; ``None``: ``goal`` alone).
      patrol: after the last goal, start again with the first, until the time limit (with one
        goal: back and forth between the start and the goal).
      latency: ``0`` (planning takes no simulated time), ``"measured"`` (the measured
        planning time, rounded up to whole ticks, passes before a plan takes over) or a fixed
        latency in seconds (module docstring).
      discover_obstacles: the static obstacles are unknown until they come within the sensor
        radius (method §10's partial knowledge); the robot then remembers them.
      pedestrians: ``"replay"`` or ``"reactive"`` (:mod:`planner.sim.pedestrians`, method §14).
      planner: the name of the navigator driven (``planner.sim.planners``); ``"rrtx"`` is the
        one :func:`make_navigator` builds from ``cost`` and ``model``.
      retime: the RRTX navigator executes its plan's geometry at ``v_max`` where that costs no
        more, carries no more danger and no more timed danger (the calibrated SM in time,
        ``sm-timed``) than the plan (docs/rrtx.md choice 19); ``False``: the plan's own timing.
    """

    start: tuple[float, float] | None = None
    goal: tuple[float, float] | None = None
    goals: tuple[tuple[float, float], ...] | None = None
    t0: float | None = None
    time_limit: float | None = None
    cost: str = "danger"
    model: str = "sm"
    seed: int = 0
    n_init: int = 2000
    samples_per_tick: int = 5
    sensor_radius: float = SENSOR_RADIUS
    dt: float = TICK
    v_max: float = V_MAX
    robot_radius: float = ROBOT_RADIUS
    goal_tolerance: float = GOAL_TOLERANCE
    horizon: float = HORIZON
    epsilon: float = 0.05
    patrol: bool = False
    latency: float | str = 0.0
    discover_obstacles: bool = False
    pedestrians: str = "replay"
    planner: str = "rrtx"
    sampling: str = SAMPLINGS[0]
    retime: bool = True

    def resolve(self, scene: Scene) -> RunConfig:
        """This config with the scene's defaults filled in, checked; ``ValueError`` names the
        offending field and its value."""
        if self.cost not in COSTS:
            raise ValueError(f"cost must be one of {', '.join(COSTS)}; got {self.cost!r}")
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}; got {self.model!r}")
        if self.sampling not in SAMPLINGS:
            raise ValueError(
                f"sampling must be one of {', '.join(SAMPLINGS)}; got {self.sampling!r}"
            )
        if self.pedestrians not in PEDESTRIAN_MODES:
            raise ValueError(
                f"pedestrians must be one of {', '.join(PEDESTRIAN_MODES)}; "
                f"got {self.pedestrians!r}"
            )
        start = scene.check_free(
            scene.start if self.start is None else self.start, "start", self.robot_radius
        )
        if self.goals is not None:
            if len(self.goals) == 0:
                raise ValueError("goals must hold at least one goal (x, y); got ()")
            goals = tuple(
                tuple(float(v) for v in scene.check_free(g, "goal", self.robot_radius))
                for g in self.goals
            )
        else:
            goal = scene.check_free(
                scene.goal if self.goal is None else self.goal, "goal", self.robot_radius
            )
            goals = ((float(goal[0]), float(goal[1])),)
        if self.patrol and len(goals) == 1:  # back and forth between the start and the goal
            goals = (goals[0], (float(start[0]), float(start[1])))
        goal = goals[0]
        t0 = scene.t0 if self.t0 is None else float(self.t0)
        lo, hi = scene.crowd.t_first, scene.crowd.t_last
        if not (math.isfinite(t0) and 0.0 <= t0 <= hi):
            raise ValueError(
                f"t0 must be a time in [0, {hi:.1f}] s of the {scene.name} sequence; got {t0!r}"
            )
        del lo
        limit = scene.time_limit if self.time_limit is None else float(self.time_limit)
        if not (math.isfinite(limit) and limit > 0.0):
            raise ValueError(f"time_limit must be a positive number of seconds; got {limit!r}")
        remaining = hi - t0
        if limit > remaining + 1e-9:
            raise ValueError(
                f"time_limit {limit:g} s is longer than the {remaining:g} s of the {scene.name} "
                f"sequence left after t0 = {t0:g} s"
            )
        if not (self.sensor_radius > 0):  # inf is allowed: every pedestrian in range
            raise ValueError(f"sensor_radius must be > 0; got {self.sensor_radius!r}")
        latency = self.latency
        if isinstance(latency, str):
            if latency not in LATENCY_MODES:
                raise ValueError(
                    f"latency must be {' or '.join(LATENCY_MODES)} or a number of seconds "
                    f">= 0; got {latency!r}"
                )
        elif isinstance(latency, bool) or not (
            isinstance(latency, int | float) and math.isfinite(latency) and latency >= 0
        ):
            raise ValueError(
                f"latency must be measured or a number of seconds >= 0; got {latency!r}"
            )
        else:
            latency = float(latency)
        if not isinstance(self.retime, bool | np.bool_):
            raise ValueError(f"retime must be True or False; got {self.retime!r}")
        for name in ("n_init", "samples_per_tick"):
            value = getattr(self, name)
            if not (isinstance(value, int | np.integer) and value >= 0):
                raise ValueError(f"{name} must be an integer >= 0; got {value!r}")
        return dataclasses.replace(
            self,
            start=(float(start[0]), float(start[1])),
            goal=goal,
            goals=goals,
            t0=t0,
            time_limit=limit,
            latency=latency,
        )


@dataclasses.dataclass
class TickState:
    """What an observer (the rerun viewer) sees at one tick, before the robot moves."""

    k: int
    t: float
    robot: np.ndarray  # (2,)
    ped_ids: np.ndarray  # (H,) ids of the pedestrians present
    ped_pose: np.ndarray  # (H, 3)
    sensed: np.ndarray  # (H,) bool
    plan: np.ndarray  # (N, 3) rows (x, y, t) on the run clock
    tick_ms: float
    clearance_center: float  # nearest pedestrian centre (m), inf if none
    clearance_surface: float  # nearest pedestrian surface (m), inf if none


class Observer(Protocol):
    def start(self, scene: Scene, config: RunConfig, planner: Any, model: Any) -> None: ...

    def tick(self, state: TickState, planner: Any) -> None: ...

    def end(self, result: RunResult) -> None: ...


@dataclasses.dataclass
class RunResult:
    """A finished run: trajectory, pedestrians seen by the metrics, plans, timings, metrics.

    Attributes:
      t: ``(T,)`` seconds from the start of the run, every ``dt``.
      xy, velocity: ``(T, 2)`` robot position and the velocity held until the next sample.
      outcome: ``"goal"``, ``"collision"`` (static obstacle) or ``"time_limit"``.
      ped_ids: ``(P,)`` ids of every pedestrian present at some tick.
      ped_pose: ``(T, P, 3)`` their poses, NaN while absent; ``ped_velocity`` ``(T, P, 2)``.
      sensed: ``(T, P)`` whether the robot sensed them.
      plans: per tick the plan ``(N, 3)`` ``(x, y, t)`` on the run clock the robot executed
        (empty: no path).
      tick_ms: ``(T,)`` planning time of each tick (ms; NaN at ticks where the planner was
        still busy with an earlier call, in latency mode).
      grow_s: seconds spent growing the initial graph and compiling the danger kernels.
      time_no_path: seconds the robot had no path to the goal.
      metrics: the method §10 metrics (:func:`planner.sim.metrics.compute_metrics`) and those
        of a long run (:func:`planner.sim.metrics.long_run_metrics`).
      goal_index: ``(T,)`` the goal driven to at each tick, an index into ``config.goals``.
      graph_nodes: ``(T,)`` live nodes of the navigator's graph (``None`` without a graph).
      rss_mb: ``(T,)`` resident memory of the process (MB, sampled once a second, NaN between).
      plan_from: ``(T,)`` the tick whose planning call made the executed plan (latency mode:
        earlier than the tick while a stale plan is executed; -1 before any plan).
    """

    scene: str
    config: RunConfig
    t: np.ndarray
    xy: np.ndarray
    velocity: np.ndarray
    outcome: str
    ped_ids: np.ndarray
    ped_pose: np.ndarray
    ped_velocity: np.ndarray
    sensed: np.ndarray
    plans: list[np.ndarray]
    tick_ms: np.ndarray
    grow_s: float
    time_no_path: float
    metrics: dict[str, Any]
    goal_index: np.ndarray | None = None
    graph_nodes: np.ndarray | None = None
    rss_mb: np.ndarray | None = None
    plan_from: np.ndarray | None = None

    def metrics_json(self) -> dict[str, Any]:
        """``metrics.json``: the method §10 metrics, then how the run ended and what it was."""
        out = dict(self.metrics)
        out.update(
            outcome=self.outcome,
            time_no_path=self.time_no_path,
            grow_s=self.grow_s,
            scene=self.scene,
            planner=self.config.planner,
            pedestrians=self.config.pedestrians,
            cost=self.config.cost,
            model=self.config.model,
            sampling=self.config.sampling,
            retime=self.config.retime,
            seed=self.config.seed,
            start=list(self.config.start),
            goal=list(self.config.goal),
            goals=[list(g) for g in self.config.goals or (self.config.goal,)],
            patrol=self.config.patrol,
            latency=self.config.latency,
            discover_obstacles=self.config.discover_obstacles,
            t0=self.config.t0,
            time_limit=self.config.time_limit,
        )
        return out

    def write(self, out_dir: str | Path) -> None:
        """Writes ``trajectory.csv`` (``t,x,y,vx,vy,goal``: ``goal`` the index into the run's
        goals of the one being driven to) and ``metrics.json`` into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        goal = np.zeros(self.t.size, dtype=int) if self.goal_index is None else self.goal_index
        with open(out / "trajectory.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "x", "y", "vx", "vy", "goal"])
            for tk, (x, y), (vx, vy), g in zip(self.t, self.xy, self.velocity, goal):
                row = [f"{tk:.1f}", f"{x:.6f}", f"{y:.6f}", f"{vx:.6f}", f"{vy:.6f}", int(g)]
                w.writerow(row)
        with open(out / "metrics.json", "w") as f:
            json.dump(self.metrics_json(), f, indent=2)
            f.write("\n")


def load_danger_model(model: str):
    """The motion model of the danger cost: ``sm`` (the paper's parameters), ``gmr``, ``gmm``
    (its conditional box index), ``gmm-line`` and ``gmm-box`` (the same mixture with the paper's
    line integral or the plain box masses, :attr:`hrdanger.GMM.pdi`), ``sm-timed`` (the
    calibrated SM with its calibrated speed spread, a ``hd.TimedStochasticModel``).

    ``gmr`` and the GMMs are the fitted models of ``data/models`` (``hrnav fit``); a missing fit
    is a ``ValueError`` that says how to make it.
    """
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}; got {model!r}")
    try:
        models = hd.load_models()
    except (FileNotFoundError, KeyError, ValueError, OSError):
        models = {}  # no fitted models yet: the SM falls back to the paper's parameters
    if model == "sm":
        return models.get("sm_paper", hd.StochasticModel())
    if model == "sm-timed":
        if "sm_timed" not in models:
            raise ValueError(
                "model 'sm-timed' needs the fitted models of data/models: run `hrnav fit`"
            )
        return models["sm_timed"]
    base, _, pdi = model.partition("-")
    if base not in models:
        raise ValueError(f"model {model!r} needs the fitted models of data/models: run `hrnav fit`")
    return dataclasses.replace(models[base], pdi=pdi) if pdi else models[base]


def make_navigator(
    scene: Scene,
    config: RunConfig,
    model=None,
    max_humans: int = 16,
    predict_humans: float | None = None,
) -> Navigator:
    """The RRTX navigator of method §8 for ``config`` (resolved), with the run's cost, its graph
    grown from the start (at run time 0) and the danger kernels compiled for up to
    ``max_humans`` sensed people; ``predict_humans`` as :class:`~planner.rrtx.RRTX`'s (the
    ``rrtx-cv`` baseline)."""
    x0, x1, y0, y1 = scene.bounds
    cost = None
    if config.cost != "length":
        timed = isinstance(model, hd.TimedStochasticModel)
        cost = DangerCost(model, timed=timed, sampling=config.sampling)
    judge = None
    if config.retime and cost is not None and not cost.timed:
        # a danger-aware plan's retiming is judged by a danger that sees time (a timed cost
        # judges itself), over the whole window: a plan's danger past a 4 s prediction would
        # read as none, so any plan that gets further within 4 s (a faster one) would look
        # more dangerous. The length cost (and rrtx-cv) knows no danger and gets no judge: a
        # baseline that does not price danger must not be handed a danger model here
        # (a plan's few segments per call: the direct kernel only, so its warm-up is short)
        judge = DangerCost(
            load_danger_model("sm-timed"), timed=True, horizon=config.horizon, small_calls=True
        )
    return Navigator(
        ((x0, x1), (y0, y1)),
        [] if config.discover_obstacles else scene.obstacles(),
        config.goal,
        cost=cost,
        nodes=config.n_init,
        seed=config.seed,
        start=config.start,
        t0=0.0,
        samples_per_tick=config.samples_per_tick,
        max_humans=max_humans,
        tick=config.dt,
        horizon=config.horizon,
        v_max=config.v_max,
        robot_radius=config.robot_radius,
        goal_tolerance=config.goal_tolerance,
        epsilon=config.epsilon,
        retime=config.retime,
        retime_danger=judge,
        predict_humans=predict_humans,
    )


class StraightLineNavigator:
    """A stand-in navigator: straight to the goal at ``v_max``, obstacles and people ignored
    (``reachable=False``: it never finds a path and the robot waits). For tests of the
    simulation loop, the metrics and the viewer that should not depend on RRTX. It records
    what each step was given (``humans``: ``(poses, t)`` per step). With ``stop_within`` it
    plans to stand still while a sensed person is that close; ``delay`` makes each step take
    that many seconds of wall time (a planner that is slow, for the latency mode)."""

    def __init__(
        self,
        goal,
        v_max: float = V_MAX,
        reachable: bool = True,
        tick: float = TICK,
        goal_tolerance: float = GOAL_TOLERANCE,
        stop_within: float | None = None,
        delay: float = 0.0,
    ):
        self.goal = np.asarray(goal, dtype=float)
        self.v_max = float(v_max)
        self.reachable = reachable
        self.tick = float(tick)
        self.goal_tolerance = float(goal_tolerance)
        self.stop_within = stop_within
        self.delay = float(delay)
        self.humans: list[tuple[np.ndarray, float]] = []
        self.reached = False
        self._plan = np.zeros((0, 3))
        self._robot = None

    def step(self, t, robot_xy, humans_xytheta, obstacles=None, *, humans_velocity=None):
        if self.delay > 0:
            time.sleep(self.delay)
        robot = np.asarray(robot_xy, dtype=float)
        humans = np.asarray(humans_xytheta, dtype=float)
        self._robot = robot.copy()
        self.humans.append((humans.copy(), float(t)))
        d = self.goal - robot
        n = float(np.linalg.norm(d))
        self.reached = n <= self.goal_tolerance
        if not self.reachable:
            self._plan = np.zeros((0, 3))
            return np.zeros(2)
        if self.stop_within is not None and len(humans):
            if np.min(np.linalg.norm(humans[:, :2] - robot, axis=1)) <= self.stop_within:
                self._plan = np.array([[*robot, t], [*robot, t + 60.0]])  # stand still
                return np.zeros(2)
        self._plan = np.array([[*robot, t], [*self.goal, t + n / self.v_max]])
        if self.reached:
            return np.zeros(2)
        return d / n * min(self.v_max, n / self.tick)

    def set_goal(self, goal_xy) -> None:
        self.goal = np.asarray(goal_xy, dtype=float)

    def path(self) -> np.ndarray:
        return self._plan.copy()

    def snapshot(self) -> dict:
        """The graph as RRTX's ``snapshot()``: the goal (root) and the robot's node."""
        robot = self.goal if self._robot is None else self._robot
        return {
            "states": np.stack([self.goal, robot]),
            "g": np.zeros(2),
            "lmc": np.zeros(2),
            "parent": np.array([-1, 0]),
            "edges": np.array([[1, 0]]),
            "edge_cost": np.array([np.linalg.norm(self.goal - robot)]),
            "root": 0,
            "robot": 1,
            "robot_state": robot.copy(),
        }


def tick_timing(
    scene: Scene, config: RunConfig | None = None, n_nodes: int = 3000
) -> dict[str, float]:
    """method §13: replanning time per tick (costs updated, queue reduced) on a replay with every
    pedestrian in range, on a graph of at least ``n_nodes`` nodes. Returns ``tick_ms_median``,
    ``tick_ms_p95``, ``tick_ms_max``, the number of ticks and the mean number of pedestrians."""
    cfg = dataclasses.replace(config or RunConfig(), sensor_radius=math.inf, n_init=max(n_nodes, 1))
    result = simulate(scene, cfg)
    present = np.all(np.isfinite(result.ped_pose), axis=2).sum(axis=1)
    return {
        "tick_ms_median": result.metrics["tick_ms_median"],
        "tick_ms_p95": result.metrics["tick_ms_p95"],
        "tick_ms_max": result.metrics["tick_ms_max"],
        "ticks": int(result.t.size),
        "pedestrians_mean": float(present.mean()),
    }


class _Compiles:
    """XLA compilations in this process (``jax.monitoring``'s compile events, which also fire
    when a kernel comes from the persistent cache: any of them inside a tick stalls it)."""

    count = 0
    _registered = False

    @classmethod
    def now(cls) -> int:
        if not cls._registered:

            def on_event(name, *args, **kwargs):
                if name == "/jax/core/compile/backend_compile_duration":
                    cls.count += 1

            jax.monitoring.register_event_duration_secs_listener(on_event)
            cls._registered = True
        return cls.count


def resident_mb() -> float:
    """The process's resident memory now (MB): ``/proc/self/statm`` where there is one, else
    the peak (``ru_maxrss``)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except (OSError, ValueError, IndexError):
        return peak_rss_mb()


def peak_rss_mb() -> float:
    """The process's peak resident memory (MB; Linux reports ``ru_maxrss`` in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def obstacle_distance(ob, point: np.ndarray) -> float:
    """Distance (m) from ``point (2,)`` to a static obstacle's surface (negative inside)."""
    if isinstance(ob, Disc):
        return float(np.hypot(*(point - ob.center)) - ob.radius)
    return float(polygon_signed_distance(point, ob.vertices))


def planning_ticks(latency: float | str, seconds: float, dt: float) -> int:
    """Ticks until a plan computed in ``seconds`` takes over: 0 without latency; else the
    latency (measured: ``seconds``) rounded up to whole ticks, at least one."""
    if latency == 0.0:
        return 0
    wait = seconds if latency == "measured" else float(latency)
    return max(1, math.ceil(wait / dt - 1e-9))


def simulate(
    scene: Scene,
    config: RunConfig | None = None,
    *,
    planner: NavigatorProtocol | None = None,
    pedestrians: Pedestrians | None = None,
    model=None,
    observer: Observer | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> RunResult:
    """Runs one simulation of method §10 and returns its :class:`RunResult`.

    Args:
      scene: the map and the crowd (:mod:`planner.sim.scenes`).
      config: the run; ``None`` is the scene's default danger-aware SM run.
      planner: a navigator (:class:`~planner.navigator.NavigatorProtocol`) heading for the
        first goal; by default the RRTX one of :func:`make_navigator`, grown and compiled for
        every human bucket the run can need before the robot starts.
      pedestrians: the people (:class:`~planner.sim.pedestrians.Pedestrians`); by default
        the scene's crowd replayed.
      model: the danger model; by default :func:`load_danger_model` of ``config.model``.
      observer: receives the start, every tick and the end (the rerun viewer).
      progress: called as ``progress(t, time_limit)`` after every tick.
    """
    cfg = (config or RunConfig()).resolve(scene)
    if model is None and cfg.cost == "danger":
        model = load_danger_model(cfg.model)
    if pedestrians is None:
        pedestrians = make_pedestrians(cfg.pedestrians, scene)
    tic = time.perf_counter()
    if planner is None:
        # every human bucket the run can need: at most everyone present at once
        most = ReplayPedestrians(scene.crowd).max_present(cfg.t0, cfg.t0 + cfg.time_limit)
        planner = make_navigator(scene, cfg, model, max_humans=most)
    grow_s = time.perf_counter() - tic
    if observer is not None:
        observer.start(scene, cfg, planner, model)

    goals = [np.asarray(g, dtype=float) for g in cfg.goals]
    visit = 0  # the goal driven to: goals[visit % len(goals)]
    goal = goals[0]
    unknown = list(scene.obstacles()) if cfg.discover_obstacles else []
    discovered: list = []
    robot = np.asarray(cfg.start, dtype=float)
    pedestrians.reset(cfg.t0)
    n_max = int(math.floor(cfg.time_limit / cfg.dt + 1e-9)) + 1
    times, positions, plans, tick_ms, visits, nodes, rss = [], [], [], [], [], [], []
    plan_from, compiles, latency_ticks, tick_cpu = [], [], [], []
    seen: dict[int, int] = {}  # pedestrian id -> column
    rows_ids, rows_pose, rows_vel, rows_sensed = [], [], [], []
    time_no_path = 0.0
    goals_reached = 0
    outcome = "time_limit"
    # latency mode: the robot executes the last plan that took over (its command held where
    # the navigator gives no timed plan, or is reactive); a new one waits in `pending` until
    # its tick comes
    active, active_cmd, active_from = np.zeros((0, 3)), np.zeros(2), -1
    reactive = bool(getattr(planner, "reactive", False))
    pending = None  # (plan, command, tick it was computed at, tick it takes over)
    free_at = 0  # latency mode: the first tick at which the planner is free again
    for k in range(n_max):
        t = k * cfg.dt
        ids, poses, vel = pedestrians.state()
        sensed = np.linalg.norm(poses[:, :2] - robot, axis=1) <= cfg.sensor_radius
        if unknown:
            near = [obstacle_distance(ob, robot) <= cfg.sensor_radius for ob in unknown]
            discovered += [ob for ob, n in zip(unknown, near) if n]
            unknown = [ob for ob, n in zip(unknown, near) if not n]
        if pending is not None and k >= pending[3]:
            active, active_cmd, active_from = pending[:3]
            pending = None
        ms = cpu_ms = math.nan
        if k >= free_at:
            c0 = _Compiles.now()
            cpu0 = time.process_time()
            tic = time.perf_counter()
            command = planner.step(
                t,
                robot,
                poses[sensed],
                list(discovered) if cfg.discover_obstacles else None,
                humans_velocity=vel[sensed],
            )
            plan = planner.path()
            seconds = time.perf_counter() - tic
            ms = 1e3 * seconds
            cpu_ms = 1e3 * (time.process_time() - cpu0)
            compiles.append(_Compiles.now() - c0)
            wait = planning_ticks(cfg.latency, seconds, cfg.dt)
            latency_ticks.append(wait)
            if wait == 0:
                active, active_cmd, active_from = plan, np.asarray(command, dtype=float), k
            else:
                pending = (plan, np.asarray(command, dtype=float), k, k + wait)
                free_at = k + wait
        else:
            compiles.append(0)
        if cfg.latency != 0.0:
            # a planner follows its stale timed plan; a reactive navigator (social force,
            # ORCA), whose path() is only the line to its goal, holds its stale command
            command = (
                follow_plan(active, t, robot, cfg.dt, cfg.v_max)
                if len(active) and not reactive
                else active_cmd
            )
        for i in ids:
            seen.setdefault(int(i), len(seen))
        times.append(t)
        positions.append(robot.copy())
        plans.append(active)
        plan_from.append(active_from)
        tick_ms.append(ms)
        tick_cpu.append(cpu_ms)
        visits.append(visit)
        nodes.append(getattr(planner, "graph_nodes", math.nan))
        rss.append(resident_mb() if k % round(1.0 / cfg.dt) == 0 else math.nan)
        rows_ids.append(ids)
        rows_pose.append(poses)
        rows_vel.append(vel)
        rows_sensed.append(sensed)
        if observer is not None:
            centre = np.linalg.norm(poses[:, :2] - robot, axis=1)
            surface = metrics_mod.rectangle_surface_distance(robot[None], poses, cfg.robot_radius)
            observer.tick(
                TickState(
                    k=k,
                    t=t,
                    robot=robot.copy(),
                    ped_ids=ids,
                    ped_pose=poses,
                    sensed=sensed,
                    plan=active,
                    tick_ms=ms,
                    clearance_center=float(centre.min()) if centre.size else math.inf,
                    clearance_surface=float(surface.min()) if surface.size else math.inf,
                ),
                planner,
            )
        if progress is not None:
            progress(t, cfg.time_limit)
        no_path = active.shape[0] == 0
        if np.linalg.norm(robot - goal) <= cfg.goal_tolerance:
            goals_reached += 1
            if visit + 1 == len(goals) and not cfg.patrol:
                outcome = "goal"
                break
            visit += 1
            goal = goals[visit % len(goals)]
            planner.set_goal(goal)
            # the plan for the old goal ends here; the next planning call is for the new one
            active, active_cmd, active_from, pending = np.zeros((0, 3)), np.zeros(2), -1, None
            free_at = k + 1
            command = np.zeros(2)
            no_path = False
        if float(scene.static_clearance(robot)) < cfg.robot_radius - 1e-9:
            outcome = "collision"
            break
        if k == n_max - 1:
            break
        if no_path:
            time_no_path += cfg.dt  # no path: the robot waits (method §11)
        command = np.asarray(command, dtype=float)
        # people and robot move together from the tick's state: the reactive people react to
        # the robot where it is now and to its command
        pedestrians.step(cfg.dt, robot, command)
        robot = robot + cfg.dt * command
    rss_end = peak_rss_mb()  # before the run's arrays are assembled below

    t_arr = np.asarray(times)
    xy = np.asarray(positions)
    n_t, n_p = len(times), len(seen)
    ped_ids = np.zeros(n_p, dtype=int)
    ped_pose = np.full((n_t, n_p, 3), np.nan)
    ped_vel = np.full((n_t, n_p, 2), np.nan)
    sensed_m = np.zeros((n_t, n_p), dtype=bool)
    for i, col in seen.items():
        ped_ids[col] = i
    for k in range(n_t):
        cols = np.asarray([seen[int(i)] for i in rows_ids[k]], dtype=int)
        if cols.size:
            ped_pose[k, cols] = rows_pose[k]
            ped_vel[k, cols] = rows_vel[k]
            sensed_m[k, cols] = rows_sensed[k]
    visits_a = np.asarray(visits, dtype=int)
    sequence = np.array([goals[i % len(goals)] for i in range(int(visits_a.max()) + 1)])
    # a patrol never ends at a goal: it succeeds once it has been round every goal
    success = outcome == "goal" or (cfg.patrol and goals_reached >= len(goals))
    metrics = metrics_mod.compute_metrics(
        t_arr,
        xy,
        np.asarray(cfg.start),
        sequence[-1],
        ped_pose=ped_pose,
        ped_velocity=ped_vel,
        plans=plans,
        tick_ms=np.asarray(tick_ms),
        success=success,
        robot_radius=cfg.robot_radius,
        goal_tolerance=cfg.goal_tolerance,
        goals=sequence,
        goal_index=visits_a,
    )
    graph_nodes = np.asarray(nodes, dtype=float)
    has_graph = bool(np.all(np.isfinite(graph_nodes)))
    rss_a = np.asarray(rss, dtype=float)
    metrics.update(
        metrics_mod.long_run_metrics(
            t_arr,
            np.asarray(tick_ms),
            goals_reached=goals_reached,
            graph_nodes=graph_nodes if has_graph else None,
            rss_mb=rss_a,
            rss_peak_mb=rss_end,
            latency_ticks=np.asarray(latency_ticks),
            tick_compiles=np.asarray(compiles),
            tick_cpu_ms=np.asarray(tick_cpu),
            humans_sensed=sensed_m.sum(axis=1),
            dt=cfg.dt,
        )
    )
    result = RunResult(
        scene=scene.name,
        config=cfg,
        t=t_arr,
        xy=xy,
        velocity=metrics_mod.step_velocity(t_arr, xy),
        outcome=outcome,
        ped_ids=ped_ids,
        ped_pose=ped_pose,
        ped_velocity=ped_vel,
        sensed=sensed_m,
        plans=plans,
        tick_ms=np.asarray(tick_ms),
        grow_s=grow_s,
        time_no_path=round(time_no_path, 10),
        metrics=metrics,
        goal_index=visits_a % len(goals),
        graph_nodes=graph_nodes.astype(int) if has_graph else None,
        rss_mb=rss_a,
        plan_from=np.asarray(plan_from, dtype=int),
    )
    if observer is not None:
        observer.end(result)
    return result
