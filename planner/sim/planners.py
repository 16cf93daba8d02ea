"""The planners a simulation can drive, by name: one table (method §14).

:data:`PLANNERS` maps each benchmark name to how its navigator is built for a scene and a run;
``hrnav simulate --planner`` and ``hrnav benchmark --planners`` read it, and a new planner is
one more row. Every navigator gets the scene's static obstacles, the run's goal, the speed limit
(``RunConfig.v_max``, 2 m/s) and the robot radius (``RunConfig.robot_radius``, 0.2 m).

- ``rrtx-length``: RRTX in space-time, length-only cost (method §7, §8);
- ``rrtx-sm`` / ``rrtx-gmr`` / ``rrtx-gmm``: RRTX with the danger cost of the SM / GMR / GMM
  (the GMM's conditional box index, on the SM/GMR scale); ``rrtx-gmm-line``: the GMM with the
  paper's line integral of its density (``hrdanger.GMM.pdi``);
- ``rrtx-sm-timed``: RRTX with the timed danger cost (method §5b) of the calibrated SM in time
  (``hd.load_models()["sm_timed"]``);
- ``rrtx-cv``: RRTX, length cost, people extruded in space-time along a constant-velocity
  prediction for 3 s (:mod:`planner.rrtx.predicted`);
- ``social-force``: the robot as a social-force agent
  (:class:`planner.baselines.SocialForceNavigator`);
- ``orca``: ORCA through RVO2 (:class:`planner.baselines.ORCANavigator`, ``hrdanger[orca]``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from planner.baselines import ORCANavigator, SocialForceNavigator
from planner.sim import simulation
from planner.sim.pedestrians import ReplayPedestrians
from planner.sim.scenes import Scene

__all__ = [
    "PlannerSpec",
    "PLANNERS",
    "PLANNER_NAMES",
    "make",
    "simulate",
    "benchmark_name",
    "CV_HORIZON",
]

#: The constant-velocity prediction horizon of ``rrtx-cv`` (s).
CV_HORIZON = 3.0


@dataclasses.dataclass(frozen=True)
class PlannerSpec:
    """One row of :data:`PLANNERS`: ``build(scene, config, max_humans)`` returns the navigator
    for a resolved :class:`~planner.sim.simulation.RunConfig`."""

    summary: str
    build: Callable


def _rrtx(cost: str, model: str | None):
    def build(scene: Scene, config, max_humans: int):
        cfg = dataclasses.replace(config, cost=cost, model=model or "sm")
        danger = simulation.load_danger_model(cfg.model) if cost == "danger" else None
        return simulation.make_navigator(scene, cfg, danger, max_humans=max_humans)

    return build


def _rrtx_cv(scene: Scene, config, max_humans: int):
    cfg = dataclasses.replace(config, cost="length")
    return simulation.make_navigator(
        scene, cfg, None, max_humans=max_humans, predict_humans=CV_HORIZON
    )


def _social_force(scene: Scene, config, max_humans: int):
    x0, x1, y0, y1 = scene.bounds
    return SocialForceNavigator(
        ((x0, x1), (y0, y1)),
        scene.obstacles(),
        config.goal,
        v_max=config.v_max,
        robot_radius=config.robot_radius,
        goal_tolerance=config.goal_tolerance,
        tick=config.dt,
    )


def _orca(scene: Scene, config, max_humans: int):
    x0, x1, y0, y1 = scene.bounds
    return ORCANavigator(
        ((x0, x1), (y0, y1)),
        scene.obstacles(),
        config.goal,
        v_max=config.v_max,
        robot_radius=config.robot_radius,
        goal_tolerance=config.goal_tolerance,
        tick=config.dt,
    )


#: The planners by benchmark name (module docstring).
PLANNERS: dict[str, PlannerSpec] = {
    "rrtx-length": PlannerSpec("RRTX, length-only cost", _rrtx("length", None)),
    "rrtx-sm": PlannerSpec("RRTX, danger cost with the SM", _rrtx("danger", "sm")),
    "rrtx-gmr": PlannerSpec("RRTX, danger cost with the GMR", _rrtx("danger", "gmr")),
    "rrtx-gmm": PlannerSpec("RRTX, danger cost with the GMM", _rrtx("danger", "gmm")),
    "rrtx-gmm-line": PlannerSpec(
        "RRTX, danger cost with the GMM's line integral (the paper's PDI_GMM)",
        _rrtx("danger", "gmm-line"),
    ),
    "rrtx-sm-timed": PlannerSpec(
        "RRTX, timed danger cost with the calibrated SM in time", _rrtx("danger", "sm-timed")
    ),
    "rrtx-cv": PlannerSpec(
        "RRTX, length cost, people extruded along a 3 s constant-velocity prediction", _rrtx_cv
    ),
    "social-force": PlannerSpec("the robot as a social-force agent", _social_force),
    "orca": PlannerSpec("ORCA (RVO2 through pyrvo)", _orca),
}
PLANNER_NAMES = tuple(PLANNERS)


def benchmark_name(planner: str, cost: str = "danger", model: str = "sm") -> str:
    """The :data:`PLANNERS` name of ``hrnav simulate --planner P --cost C --model M``."""
    if planner == "rrtx":
        if cost not in simulation.COSTS:
            raise ValueError(f"cost must be one of {', '.join(simulation.COSTS)}; got {cost!r}")
        if model not in simulation.MODELS:
            raise ValueError(f"model must be one of {', '.join(simulation.MODELS)}; got {model!r}")
        return "rrtx-length" if cost == "length" else f"rrtx-{model}"
    if planner not in PLANNERS:
        names = ("rrtx",) + tuple(n for n in PLANNERS if n.startswith("rrtx-cv"))
        names += tuple(n for n in PLANNERS if not n.startswith("rrtx"))
        raise ValueError(f"planner must be one of {', '.join(names)}; got {planner!r}")
    return planner


def make(name: str, scene: Scene, config, max_humans: int | None = None):
    """The navigator ``name`` of :data:`PLANNERS` for ``scene`` and ``config`` (resolved);
    ``max_humans`` defaults to the most people present at once in the run's window."""
    if name not in PLANNERS:
        raise ValueError(f"planner must be one of {', '.join(PLANNERS)}; got {name!r}")
    if max_humans is None:
        crowd = ReplayPedestrians(scene.crowd)
        max_humans = crowd.max_present(config.t0, config.t0 + config.time_limit)
    return PLANNERS[name].build(scene, config, max_humans)


def simulate(scene: Scene, config, **kwargs):
    """:func:`planner.sim.simulation.simulate` with the navigator ``config.planner`` of
    :data:`PLANNERS` (``rrtx``: the one ``config.cost`` and ``config.model`` name)."""
    cfg = config.resolve(scene)
    name = benchmark_name(cfg.planner, cfg.cost, cfg.model)
    cfg = dataclasses.replace(cfg, planner=name)
    if cfg.discover_obstacles and not name.startswith("rrtx-"):
        # the baselines are built with the map and take no obstacle updates
        raise ValueError(
            f"discover_obstacles needs an RRTX planner (rrtx, rrtx-cv); got planner {name!r}"
        )
    if name.startswith("rrtx-") and name != "rrtx-cv":
        kind = name.removeprefix("rrtx-")
        cfg = dataclasses.replace(
            cfg,
            cost="length" if kind == "length" else "danger",
            model="sm" if kind == "length" else kind,
        )
        return simulation.simulate(scene, cfg, **kwargs)
    return simulation.simulate(scene, cfg, planner=make(name, scene, cfg), **kwargs)
