"""Reactive baseline navigators the field compares against: social force and ORCA (method §14).

Both implement the navigator protocol (``step``, ``set_goal``, ``path``, ``reached``) that the
simulation loop drives, at the project's speed limit (``V_MAX`` = 2 m/s) and robot radius
(``ROBOT_RADIUS`` = 0.2 m), and are given what the RRTX navigator is given: the static obstacles,
the sensed people's poses and velocities.

- :class:`SocialForceNavigator` (``social-force``): the robot as one more agent of the social
  force model (:mod:`planner.socialforce`), heading for its goal at the speed limit: the driving
  term with ``tau = 0.5 s``, the sensed people's Moussaid et al. (2009) interaction, the
  obstacles' Helbing & Molnar (1995) repulsion measured from the robot's surface; its command is
  the integrated velocity, capped at ``v_max`` and at what stops it on the goal in one tick.
  Sensed people without a velocity count as standing.
- :class:`ORCANavigator` (``orca``): Optimal Reciprocal Collision Avoidance (van den Berg et
  al., ISRR 2011) through ``pyrvo``, the Python bindings of the RVO2 library (the optional extra
  ``hrdanger[orca]``). Each tick builds the sensed people as ORCA agents at their poses with their
  velocities as their preferred ones (ORCA assumes they take half of every avoidance; replayed
  people take none), the robot with the preferred velocity straight to its goal at ``v_max``, and
  reads the robot's new velocity after one RVO2 step. Parameters as CrowdNav's ORCA (Chen et
  al., ICRA 2019): neighbour distance 10 m, 10 neighbours, time horizon 5 s; people as discs of
  0.3 m (CrowdNav's human radius, which covers the 0.5 m x 0.3 m rectangle's 0.29 m
  circumradius). **Choice**: the obstacles' time horizon is 1 s (CrowdNav has no static
  obstacles; with RVO2's 5 s the speed towards a wall at distance ``d`` is held under
  ``d / 5 s``, and a robot whose goal lies near a wall crawls). Static discs become
  circumscribed 16-gons.

``path()`` of both is the straight line from the robot to the goal at ``v_max``, timed on the
caller's clock: they plan nothing further ahead than their next command.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import jax.numpy as jnp
import numpy as np

from planner import socialforce as sf
from planner.constants import GOAL_TOLERANCE, ROBOT_RADIUS, TICK, V_MAX
from planner.obstacles import Disc, Polygon

__all__ = ["SocialForceNavigator", "ORCANavigator", "ORCA_PARAMS", "HUMAN_RADIUS"]

#: CrowdNav's ORCA parameters (neighbor_dist, max_neighbors, time_horizon), and 1 s for the
#: obstacles' horizon (CrowdNav has no static obstacles; RVO2's 5 s keeps the speed towards a wall
#: at distance d under d / 5 s, so a robot whose goal lies 0.7 m from a wall crawls at 0.14 m/s).
ORCA_PARAMS = {
    "neighbor_dist": 10.0,
    "max_neighbors": 10,
    "time_horizon": 5.0,
    "time_horizon_obst": 1.0,
}
#: People as ORCA discs (m), CrowdNav's human radius.
HUMAN_RADIUS = 0.3


def _xy(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be two finite numbers (x, y); got {value!r}")
    return a


def _humans(poses, velocity) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(poses, dtype=float)
    if p.size == 0:
        p = p.reshape(0, 3)
    if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
        raise ValueError(f"humans_xytheta must be a finite (H, 3) array; got {poses!r}")
    if velocity is None:
        return p, np.zeros((len(p), 2))
    v = np.asarray(velocity, dtype=float).reshape(-1, 2) if np.size(velocity) else np.zeros((0, 2))
    if v.shape != (len(p), 2) or not np.all(np.isfinite(v)):
        raise ValueError(f"humans_velocity must be a finite ({len(p)}, 2) array; got {velocity!r}")
    return p, v


class _Reactive:
    """What both reactive navigators share: the goal, the clock, ``reached``, ``path``."""

    #: The command is the navigator's output; ``path()`` is only the line to the goal. Under a
    #: planning latency the simulation holds the last command that took over instead of
    #: following ``path()`` (which would drive a reactive navigator straight to its goal).
    reactive = True

    def __init__(self, bounds, obstacles, goal, v_max, robot_radius, goal_tolerance, tick):
        b = np.asarray(bounds, dtype=float).reshape(2, 2)
        if not (np.all(np.isfinite(b)) and np.all(b[:, 1] > b[:, 0])):
            raise ValueError(f"bounds must be ((x_min, x_max), (y_min, y_max)); got {bounds!r}")
        for name, value in (("v_max", v_max), ("robot_radius", robot_radius), ("tick", tick)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0; got {value!r}")
        self.bounds = b
        self.obstacles: list = list(obstacles)
        for ob in self.obstacles:
            if not isinstance(ob, Disc | Polygon):
                raise ValueError(f"obstacles must be Disc or Polygon; got {ob!r}")
        self.v_max = float(v_max)
        self.robot_radius = float(robot_radius)
        self.goal_tolerance = float(goal_tolerance)
        self.tick = float(tick)
        self.goal = _xy("goal", goal)
        self.reached = False
        self._t: float | None = None
        self._xy: np.ndarray | None = None

    def set_goal(self, goal_xy) -> None:
        self.goal = _xy("goal", goal_xy)
        self.reached = False

    def path(self) -> np.ndarray:
        if self._xy is None or self._t is None:
            return np.zeros((0, 3))
        d = float(np.linalg.norm(self.goal - self._xy))
        return np.array([[*self._xy, self._t], [*self.goal, self._t + d / self.v_max]], dtype=float)

    def _begin(self, t, robot_xy) -> tuple[float, np.ndarray, float]:
        """Checks the tick's time and position; returns ``(t, xy, dt)``."""
        if not (isinstance(t, int | float | np.integer | np.floating) and math.isfinite(t)):
            raise ValueError(f"t must be a finite number of seconds; got {t!r}")
        t = float(t)
        if self._t is not None and t < self._t:
            raise ValueError(f"t must not go backwards: {t!r} after {self._t!r}")
        xy = _xy("robot_xy", robot_xy)
        dt = self.tick if self._t is None or t == self._t else t - self._t
        self._t, self._xy = t, xy
        self.reached = bool(np.linalg.norm(xy - self.goal) <= self.goal_tolerance)
        return t, xy, dt

    def _limit(self, xy: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
        """``v`` capped at ``v_max``, at the speed that ends on the goal within ``dt``, and
        kept inside the bounds (less the robot radius)."""
        speed = float(np.linalg.norm(v))
        cap = min(self.v_max, float(np.linalg.norm(self.goal - xy)) / dt)
        if speed > cap:
            v = v * (cap / speed)
        lo = self.bounds[:, 0] + self.robot_radius
        hi = self.bounds[:, 1] - self.robot_radius
        nxt = np.clip(xy + v * dt, np.minimum(lo, xy), np.maximum(hi, xy))
        return (nxt - xy) / dt


class SocialForceNavigator(_Reactive):
    """The robot as a social-force agent heading for its goal (module docstring).

    Args:
      bounds: ``((x_min, x_max), (y_min, y_max))``.
      obstacles: static ``Disc`` / ``Polygon`` obstacles.
      goal: ``(x, y)``.
      v_max: speed limit and desired speed (m/s).
      params: the social force parameters.
    """

    def __init__(
        self,
        bounds,
        obstacles: Iterable[Disc | Polygon],
        goal: Sequence[float],
        *,
        v_max: float = V_MAX,
        robot_radius: float = ROBOT_RADIUS,
        goal_tolerance: float = GOAL_TOLERANCE,
        tick: float = TICK,
        params: sf.SocialForceParams = sf.MOUSSAID_2009,
    ):
        super().__init__(bounds, obstacles, goal, v_max, robot_radius, goal_tolerance, tick)
        self.params = params
        polys = [ob.vertices for ob in self.obstacles if isinstance(ob, Polygon)]
        circles = [(*ob.center, ob.radius) for ob in self.obstacles if isinstance(ob, Disc)]
        self._obs = sf.obstacle_arrays(polys, np.asarray(circles, float).reshape(-1, 3))
        self.velocity = np.zeros(2)

    def step(self, t, robot_xy, humans_xytheta, obstacles=None, *, humans_velocity=None):
        t, xy, dt = self._begin(t, robot_xy)
        poses, vel = _humans(humans_xytheta, humans_velocity)
        if self.reached:
            self.velocity = np.zeros(2)
            return self.velocity.copy()
        size = sf.bucket(len(poses))
        ex = np.zeros((size, 2))
        ev = np.zeros((size, 2))
        on = np.zeros(size, dtype=bool)
        ex[: len(poses)], ev[: len(poses)], on[: len(poses)] = poses[:, :2], vel, True
        a = sf.accelerations(
            jnp.asarray(xy[None]),
            jnp.asarray(self.velocity[None]),
            jnp.asarray(self.goal[None]),
            jnp.asarray([self.v_max]),
            jnp.asarray([self.robot_radius]),
            jnp.ones(1, dtype=bool),
            jnp.asarray(ex),
            jnp.asarray(ev),
            jnp.asarray(on),
            self._obs,
            self.params,
        )
        a = np.asarray(a, dtype=float)[0]
        if not np.all(np.isfinite(a)):
            raise FloatingPointError(f"social force navigator: non-finite acceleration at t={t}")
        self.velocity = self._limit(xy, self.velocity + dt * a, dt)
        return self.velocity.copy()


def _polygon_ccw(vertices: np.ndarray) -> list[tuple[float, float]]:
    v = np.asarray(vertices, dtype=float)
    area2 = np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1])
    return [tuple(p) for p in (v if area2 > 0 else v[::-1])]


class ORCANavigator(_Reactive):
    """ORCA through ``pyrvo`` (RVO2), the robot one agent among the sensed people (module
    docstring). Needs the optional extra ``hrdanger[orca]``."""

    def __init__(
        self,
        bounds,
        obstacles: Iterable[Disc | Polygon],
        goal: Sequence[float],
        *,
        v_max: float = V_MAX,
        robot_radius: float = ROBOT_RADIUS,
        goal_tolerance: float = GOAL_TOLERANCE,
        tick: float = TICK,
        human_radius: float = HUMAN_RADIUS,
        neighbor_dist: float = ORCA_PARAMS["neighbor_dist"],
        max_neighbors: int = ORCA_PARAMS["max_neighbors"],
        time_horizon: float = ORCA_PARAMS["time_horizon"],
        time_horizon_obst: float = ORCA_PARAMS["time_horizon_obst"],
    ):
        import pyrvo  # the optional extra hrdanger[orca], needed by this baseline only

        super().__init__(bounds, obstacles, goal, v_max, robot_radius, goal_tolerance, tick)
        self.human_radius = float(human_radius)
        self.neighbor_dist = float(neighbor_dist)
        self.max_neighbors = int(max_neighbors)
        self.time_horizon = float(time_horizon)
        self.time_horizon_obst = float(time_horizon_obst)
        self._pyrvo = pyrvo
        self._obstacle_vertices = []
        for ob in self.obstacles:
            if isinstance(ob, Polygon):
                self._obstacle_vertices.append(_polygon_ccw(ob.vertices))
            else:
                # circumscribed 16-gon: the disc lies inside it
                k = np.arange(16) * 2 * np.pi / 16
                r = ob.radius / math.cos(np.pi / 16)
                pts = ob.center + r * np.stack([np.cos(k), np.sin(k)], axis=1)
                self._obstacle_vertices.append([tuple(p) for p in pts])
        self._sim = self._new_simulator()

    def _new_simulator(self):
        """An RVO2 simulator holding the static obstacles and no agent.

        A tick builds its agents in a fresh simulator, as CrowdNav's ORCA policy does when the
        number of people changes: ``pyrvo``'s ``clear_agents`` deletes the agents but leaves
        their pointers in RVO2's agent k-d tree, which only appends agents beyond its old
        count, so a tick with fewer people than an earlier one read freed memory (pyrvo 0.4.3:
        non-finite or run-to-run different velocities).
        """
        sim = self._pyrvo.RVOSimulator()
        sim.set_time_step(self.tick)
        for vertices in self._obstacle_vertices:
            sim.add_obstacle(vertices)
        sim.process_obstacles()
        return sim

    def _agent(self, xy, radius, max_speed, velocity) -> int:
        return self._sim.add_agent(
            (float(xy[0]), float(xy[1])),
            self.neighbor_dist,
            self.max_neighbors,
            self.time_horizon,
            self.time_horizon_obst,
            float(radius),
            float(max_speed),
            (float(velocity[0]), float(velocity[1])),
        )

    def _solve(self, pref, poses, vel, xy, dt) -> np.ndarray:
        """One RVO2 step of the robot among the people; the robot's new velocity (2,)."""
        sim = self._sim = self._new_simulator()
        sim.set_time_step(dt)
        robot = self._agent(xy, self.robot_radius, self.v_max, pref)
        sim.set_agent_pref_velocity(robot, (float(pref[0]), float(pref[1])))
        for p, v in zip(poses, vel):
            speed = float(np.linalg.norm(v))
            h = self._agent(p[:2], self.human_radius, max(speed, 1e-3), v)
            sim.set_agent_pref_velocity(h, (float(v[0]), float(v[1])))
        sim.do_step()
        return np.asarray(sim.get_agent_velocity(robot).to_tuple(), dtype=float)

    def step(self, t, robot_xy, humans_xytheta, obstacles=None, *, humans_velocity=None):
        t, xy, dt = self._begin(t, robot_xy)
        poses, vel = _humans(humans_xytheta, humans_velocity)
        if self.reached:
            return np.zeros(2)
        d = self.goal - xy
        dist = float(np.linalg.norm(d))
        pref = d / dist * min(self.v_max, dist / dt) if dist > 0 else np.zeros(2)
        v = self._solve(pref, poses, vel, xy, dt)
        if not np.all(np.isfinite(v)):
            raise FloatingPointError(f"orca navigator: non-finite velocity at t={t}")
        return self._limit(xy, v, dt)
