"""The people of a simulation, behind one protocol the loop drives (method §10, §14).

Both kinds implement :class:`Pedestrians`, what the simulation loop asks of the people each tick
(people that react see the robot's position and velocity there; replayed ones ignore it):

- :class:`ReplayPedestrians`: the recorded tracks of a scene's
  :class:`~planner.sim.scenes.Crowd` on their 0.1 s grid (method §9, §10): the people walk as
  they did, whatever the robot does (a replayed person walks through a robot that stopped).
- :class:`ReactivePedestrians`: each person follows their recorded track and avoids the robot,
  the other people and the static obstacles with the social force model
  (:mod:`planner.socialforce`, Moussaid et al. 2009 with Helbing & Molnar 1995), one jitted,
  vmapped JAX step over everybody present. A person's goal moves along their recording: the
  recorded position ``LOOKAHEAD`` = 2 s ahead (past the end of the track, the track continued
  at its last velocity), and their desired speed is the speed that reaches it in that time,
  so a person on their recording keeps its pace and one held up by the robot catches up. The
  speed cap is ``1.3 max(v0, 1 m/s)`` (Helbing & Molnar's ``1.3 v0``, with a floor so that a
  person standing still can still step aside). A person appears at the start of their
  recorded track (at the recorded position and velocity) and leaves the scene when it ends.
  **Non-overlap**: after each step a person closer to the robot's centre than ``KEEP_OUT`` =
  robot radius + the circumradius of the 0.5 m x 0.3 m pedestrian rectangle is put back on
  that circle and loses the velocity component towards the robot, so a reactive person never
  overlaps a robot that stands still (the robot can still drive into a person between two
  ticks: that contact is the robot's, see ``docs/simulation.md``).

:func:`reactive_ade` runs the reactive people with no robot and measures how far they stray from
their recordings (average displacement error per person-tick).
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import jax.numpy as jnp
import numpy as np

from planner import socialforce as sf
from planner.constants import HUMAN_DEPTH, HUMAN_WIDTH, ROBOT_RADIUS
from planner.sim.scenes import Crowd

__all__ = [
    "Pedestrians",
    "ReplayPedestrians",
    "ReactivePedestrians",
    "PEDESTRIAN_MODES",
    "make_pedestrians",
    "reactive_ade",
    "LOOKAHEAD",
    "KEEP_OUT",
]

PEDESTRIAN_MODES = ("replay", "reactive")
#: How far ahead on the recording a reactive person's goal is (s).
LOOKAHEAD = 2.0
#: Floor of the speed a reactive person may reach (m/s), times the 1.3 of Helbing & Molnar.
EVADE_SPEED = 1.0
#: Robot centre to person centre below which a reactive person would overlap the robot (m).
KEEP_OUT = ROBOT_RADIUS + 0.5 * math.hypot(HUMAN_WIDTH, HUMAN_DEPTH)
#: Speed under which a person's heading is kept (m/s), as the dataset loader does.
STILL = 0.05


@runtime_checkable
class Pedestrians(Protocol):
    """The people of a simulation, advanced tick by tick by the loop: ``reset(t0)`` puts them at
    the start time on the scene clock, ``state()`` gives those present now, ``step(dt,
    robot_xy, robot_velocity)`` advances them by ``dt`` seconds."""

    def reset(self, t0: float) -> None:
        """Start at scene time ``t0``."""

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ids (H,), poses (H, 3), velocities (H, 2))`` of the people present now."""

    def step(self, dt: float, robot_xy, robot_velocity) -> None:
        """Advance by ``dt``; reactive people see the robot, replayed ones ignore it."""


class ReplayPedestrians:
    """The recorded tracks of ``crowd``, replayed: ``state`` at ``t0 + k dt`` after ``k``
    steps of ``dt`` (the time is kept as ``t0`` plus a sum, held on the crowd's grid)."""

    def __init__(self, crowd: Crowd):
        self.crowd = crowd
        self.t = 0.0
        self._t0 = 0.0
        self._elapsed = 0.0

    def reset(self, t0: float) -> None:
        self._t0 = float(t0)
        self._elapsed = 0.0
        self.t = self._t0

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        index, poses, velocity = self.crowd.state(self.t)
        return self.crowd.ids[index], poses, velocity

    def step(self, dt: float, robot_xy=None, robot_velocity=None) -> None:
        if not (np.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be finite and >= 0; got {dt!r}")
        self._elapsed += float(dt)
        self.t = self._t0 + self._elapsed

    def max_present(self, t_from: float, t_to: float) -> int:
        """The most people present at once between scene times ``t_from`` and ``t_to``: an
        upper bound on how many the robot can sense (for compiling the danger kernels)."""
        c = self.crowd
        k0, k1 = c.tick(t_from), c.tick(t_to)
        start = np.maximum(c.k0, k0)
        end = np.minimum(c.k0 + c.length, k1 + 1)  # exclusive
        live = start < end
        if not np.any(live):
            return 0
        # +1 at each track's first tick in the window, -1 after its last: the running sum is
        # the number present at each tick
        events = np.concatenate([start[live], end[live]])
        delta = np.concatenate([np.ones(live.sum(), int), -np.ones(live.sum(), int)])
        order = np.lexsort((delta, events))  # at one tick, leavers (-1) before arrivals
        return int(np.max(np.cumsum(delta[order])))


def _check_dt(dt: float, grid: float) -> int:
    k = dt / grid
    if not (math.isfinite(k) and k > 0 and abs(k - round(k)) < 1e-6):
        raise ValueError(f"dt must be a positive multiple of the {grid:g} s crowd grid; got {dt!r}")
    return int(round(k))


class ReactivePedestrians:
    """People who follow their recordings and react by the social force model (module doc).

    Args:
      crowd: the recorded tracks.
      polygons, circles: the static obstacles the people keep off (``Scene.polygons``,
        ``Scene.circles``).
      params: the social force parameters (:data:`planner.socialforce.MOUSSAID_2009`).
      lookahead: seconds ahead on the recording of each person's goal.
      keep_out: the robot centre to person centre distance kept (m).
    """

    def __init__(
        self,
        crowd: Crowd,
        polygons=(),
        circles=None,
        params: sf.SocialForceParams = sf.MOUSSAID_2009,
        lookahead: float = LOOKAHEAD,
        keep_out: float = KEEP_OUT,
    ):
        if not (math.isfinite(lookahead) and lookahead > 0):
            raise ValueError(f"lookahead must be > 0; got {lookahead!r}")
        if not (math.isfinite(keep_out) and keep_out >= 0):
            raise ValueError(f"keep_out must be >= 0; got {keep_out!r}")
        self.crowd = crowd
        self.params = params
        self.obstacles = sf.obstacle_arrays(polygons, circles)
        self.lookahead_ticks = max(1, int(round(lookahead / crowd.dt)))
        self.keep_out = float(keep_out)
        n = len(crowd.ids)
        self.x = np.zeros((n, 2))
        self.v = np.zeros((n, 2))
        self.heading = np.zeros(n)
        self.active = np.zeros(n, dtype=bool)
        self.k = 0

    # -- the recording ---------------------------------------------------------------------
    def _recorded(self, index: np.ndarray, k: int | np.ndarray):
        """Recorded ``(xy, heading, velocity)`` of tracks ``index`` at tick(s) ``k`` (clamped
        to the track; no extrapolation)."""
        c = self.crowd
        kk = np.clip(np.asarray(k) - c.k0[index], 0, c.length[index] - 1)
        rows = c.offset[index] + kk
        return c.xy[rows], c.heading[rows], c.velocity[rows]

    def _goal(self, index: np.ndarray) -> np.ndarray:
        """The recorded position ``lookahead`` ahead, the track continued at its last
        velocity past its end."""
        c = self.crowd
        k_goal = self.k + self.lookahead_ticks
        last = c.k0[index] + c.length[index] - 1
        xy, _, _ = self._recorded(index, np.minimum(k_goal, last))
        _, _, v_end = self._recorded(index, last)
        beyond = np.maximum(k_goal - last, 0) * c.dt
        return xy + v_end * beyond[:, None]

    def _present_now(self) -> np.ndarray:
        c = self.crowd
        return (c.k0 <= self.k) & (self.k < c.k0 + c.length)

    def _enter(self, index: np.ndarray) -> None:
        if index.size:
            xy, heading, vel = self._recorded(index, self.k)
            self.x[index], self.heading[index], self.v[index] = xy, heading, vel
            self.active[index] = True

    # -- the protocol ------------------------------------------------------------------------
    def reset(self, t0: float) -> None:
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be finite; got {t0!r}")
        self.k = self.crowd.tick(t0)
        self.active[:] = False
        self._enter(np.flatnonzero(self._present_now()))

    def state(self):
        index = np.flatnonzero(self.active)
        poses = np.concatenate([self.x[index], self.heading[index, None]], axis=1)
        return self.crowd.ids[index], poses, self.v[index].copy()

    def step(self, dt: float, robot_xy=None, robot_velocity=None) -> None:
        for _ in range(_check_dt(dt, self.crowd.dt)):
            self._tick(robot_xy, robot_velocity)

    def _tick(self, robot_xy, robot_velocity) -> None:
        index = np.flatnonzero(self.active)
        if index.size:
            self._move(index, robot_xy, robot_velocity)
        self.k += 1
        now = self._present_now()
        self.active &= now  # recorded track over: the person leaves
        self._enter(np.flatnonzero(now & ~self.active))

    def _move(self, index: np.ndarray, robot_xy, robot_velocity) -> None:
        n = index.size
        size = sf.bucket(n)
        goal = self._goal(index)
        v0 = np.linalg.norm(goal - self.x[index], axis=1) / (self.lookahead_ticks * self.crowd.dt)
        vmax = self.params.max_speed_factor * np.maximum(v0, EVADE_SPEED)

        def pad(a, fill=0.0):
            out = np.full((size,) + a.shape[1:], fill, dtype=float)
            out[:n] = a
            return out

        present = np.zeros(size, dtype=bool)
        present[:n] = True
        has_robot = robot_xy is not None
        r_xy = np.zeros((1, 2)) if not has_robot else np.asarray(robot_xy, float).reshape(1, 2)
        r_v = np.zeros((1, 2)) if robot_velocity is None else np.asarray(robot_velocity, float)
        x_new, v_new = sf.sf_step(
            jnp.asarray(pad(self.x[index])),
            jnp.asarray(pad(self.v[index])),
            jnp.asarray(pad(goal)),
            jnp.asarray(pad(v0)),
            jnp.asarray(pad(vmax)),
            jnp.zeros(size),
            jnp.asarray(present),
            jnp.asarray(r_xy),
            jnp.asarray(r_v.reshape(1, 2)),
            jnp.asarray([has_robot]),
            self.obstacles,
            self.params,
            self.crowd.dt,
        )
        x_new = np.asarray(x_new, dtype=float)[:n]
        v_new = np.asarray(v_new, dtype=float)[:n]
        if has_robot and self.keep_out > 0:
            x_new, v_new = keep_off(x_new, v_new, r_xy[0], self.keep_out)
        if not (np.all(np.isfinite(x_new)) and np.all(np.isfinite(v_new))):
            raise FloatingPointError(f"social force step: non-finite state at tick {self.k}")
        self.x[index], self.v[index] = x_new, v_new
        speed = np.linalg.norm(v_new, axis=1)
        moving = speed > STILL
        h = self.heading[index]
        h[moving] = np.arctan2(v_new[moving, 1], v_new[moving, 0])
        self.heading[index] = h


def keep_off(
    x: np.ndarray, v: np.ndarray, centre: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """People ``x (H, 2)`` inside the circle ``(centre, radius)`` put back on it, their
    velocities ``v (H, 2)`` without the component towards the centre. A person exactly at the
    centre goes out along ``+x``."""
    d = x - centre
    dist = np.linalg.norm(d, axis=1)
    inside = dist < radius
    if not np.any(inside):
        return x, v
    x, v = x.copy(), v.copy()
    u = np.where(dist[:, None] > 0, d / np.where(dist > 0, dist, 1.0)[:, None], [1.0, 0.0])
    x[inside] = centre + u[inside] * radius
    inward = np.minimum(np.sum(v * u, axis=1), 0.0)
    v[inside] -= inward[inside, None] * u[inside]
    return x, v


def make_pedestrians(mode: str, scene) -> Pedestrians:
    """The people of ``scene`` (a :class:`~planner.sim.scenes.Scene`) in ``mode``
    (``replay`` or ``reactive``); ``ValueError`` on another mode."""
    if mode == "replay":
        return ReplayPedestrians(scene.crowd)
    if mode == "reactive":
        return ReactivePedestrians(scene.crowd, scene.polygons, scene.circles)
    raise ValueError(f"pedestrians must be one of {', '.join(PEDESTRIAN_MODES)}; got {mode!r}")


def reactive_ade(
    scene, t_start: float | None = None, t_end: float | None = None, **kwargs
) -> dict[str, float]:
    """How far reactive people without a robot stray from their recordings.

    Runs :class:`ReactivePedestrians` over ``[t_start, t_end]`` of the scene clock (default:
    the whole sequence) and compares every present person at every tick with their recorded
    position. Returns ``ade`` (mean displacement over person-ticks, m), ``p95`` (its 95th
    percentile), ``fde`` (mean displacement at the last tick of each track in the window),
    ``people`` (tracks seen) and ``ticks``.
    """
    crowd = scene.crowd
    t0 = crowd.t_first if t_start is None else float(t_start)
    t1 = crowd.t_last if t_end is None else float(t_end)
    peds = ReactivePedestrians(crowd, scene.polygons, scene.circles, **kwargs)
    peds.reset(t0)
    errors, last_err = [], {}
    n_ticks = int(round((t1 - t0) / crowd.dt))
    for _ in range(n_ticks + 1):
        index = np.flatnonzero(peds.active)
        if index.size:
            rec, _, _ = peds._recorded(index, peds.k)
            e = np.linalg.norm(peds.x[index] - rec, axis=1)
            errors.append(e)
            last_err.update(zip(index.tolist(), e.tolist()))
        peds.step(crowd.dt)
    err = np.concatenate(errors) if errors else np.zeros(0)
    return {
        "ade": float(err.mean()) if err.size else math.nan,
        "p95": float(np.percentile(err, 95)) if err.size else math.nan,
        "fde": float(np.mean(list(last_err.values()))) if last_err else math.nan,
        "people": len(last_err),
        "ticks": n_ticks + 1,
    }
