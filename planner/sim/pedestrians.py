"""The people of a simulation, behind one protocol the loop drives (method §10).

A :class:`Pedestrians` object holds the people of a run: ``reset(t0)`` puts them at the start
time on the scene clock, ``state()`` gives the ids, poses and velocities of those present now,
and ``step(dt, robot_xy, robot_velocity)`` advances them by ``dt`` seconds. People that react
to the robot see its position and velocity there; replayed ones ignore it.

:class:`ReplayPedestrians` replays a scene's recorded :class:`~planner.sim.scenes.Crowd` on its
0.1 s grid (method §9, §10): the people walk as they did, whatever the robot does.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from planner.sim.scenes import Crowd

__all__ = ["Pedestrians", "ReplayPedestrians", "PEDESTRIAN_MODES"]

#: The ``--pedestrians`` modes the simulation knows.
PEDESTRIAN_MODES = ("replay",)


@runtime_checkable
class Pedestrians(Protocol):
    """The people of a run (module docstring)."""

    def reset(self, t0: float) -> None:
        """Place the people at scene time ``t0`` (s)."""

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ids (H,), poses (H, 3), velocities (H, 2))`` of the people present now."""

    def step(self, dt: float, robot_xy, robot_velocity) -> None:
        """Advance by ``dt`` seconds; reactive people see the robot, replayed ones ignore it."""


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
