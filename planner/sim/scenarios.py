"""Start/goal pairs across a scene's flow of people: the scenario rule of the benchmark (§14).

For every scene the same seeded rule (``docs/simulation.md``), from the scene's tracks only:

1. **The flow.** The main walking direction ``u`` is the principal axis of the people's unit
   velocity vectors (moving faster than 0.3 m/s; the eigenvector of their second-moment matrix,
   so opposite directions count alike); ``w`` is perpendicular to it. The walked area is the
   5 %-95 % quantile range of the recorded positions along ``u`` and along ``w``.
2. **Pair ``i`` of seed ``s``** draws from ``numpy.random.default_rng([s, i])`` (adding pairs
   or seeds never changes the others): the robot crosses the flow, from ``EDGE`` = 0.5 m inside
   one side of the walked area along ``w`` (which side by a fair coin) to 0.5 m inside the
   other; the start's position along ``u`` is uniform over the walked range less 1 m at each
   end, the goal's within ``SPREAD`` = 3 m of it. Start and goal must lie in the map with the
   robot's radius to spare, clear of the static obstacles by ``CLEAR`` = 0.3 m, and at least
   3 m apart.
3. **The start time** ``t0`` is uniform over the recording (5 s from either end, room for the
   time limit), redrawn until somebody comes within ``NEAR`` = 1.5 m of the straight
   start-goal segment in the first ``LOOKAHEAD`` = 6 s (there is someone to avoid); after
   ``MAX_DRAWS`` draws the last draw clear of the obstacles is kept.

The planner seed of pair ``i`` of seed ``s`` is ``1000 s + i``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from planner.constants import ROBOT_RADIUS

__all__ = ["Scenario", "flow_axes", "draw_scenarios"]

MOVING = 0.3
EDGE = 0.5
END = 1.0
SPREAD = 3.0
CLEAR = 0.3
MIN_LENGTH = 3.0
NEAR = 1.5
LOOKAHEAD = 6.0
MARGIN_T = 5.0
MAX_DRAWS = 500


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One start/goal pair of a scene: ``pair`` of ``seed``, with its start time ``t0`` on the
    scene clock and the planner seed."""

    scene: str
    pair: int
    seed: int
    start: tuple[float, float]
    goal: tuple[float, float]
    t0: float
    planner_seed: int


def flow_axes(scene) -> tuple[np.ndarray, np.ndarray, tuple[float, float], tuple[float, float]]:
    """``(u, w, (u_lo, u_hi), (w_lo, w_hi))``: the main walking direction, its perpendicular
    and the 5 %-95 % ranges of the recorded positions along each (module docstring)."""
    c = scene.crowd
    speed = np.linalg.norm(c.velocity, axis=1)
    moving = speed > MOVING
    if np.count_nonzero(moving) < 2:
        raise ValueError(f"scene {scene.name!r}: too few moving people to find a flow")
    d = c.velocity[moving] / speed[moving, None]
    vals, vecs = np.linalg.eigh(d.T @ d)
    u = vecs[:, int(np.argmax(vals))]
    u = u if (u[0] > 0 or (u[0] == 0 and u[1] > 0)) else -u  # a fixed sign, for the record
    w = np.array([-u[1], u[0]])
    pu, pw = c.xy @ u, c.xy @ w
    return (
        u,
        w,
        (float(np.quantile(pu, 0.05)), float(np.quantile(pu, 0.95))),
        (float(np.quantile(pw, 0.05)), float(np.quantile(pw, 0.95))),
    )


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    s = np.clip(((p - a) @ d) / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * d), axis=1)


def _someone_near(scene, start: np.ndarray, goal: np.ndarray, t0: float) -> bool:
    for tau in np.arange(0.0, LOOKAHEAD + 1e-9, 0.5):
        _, poses, _ = scene.crowd.state(t0 + tau)
        if len(poses) and _segment_distance(poses[:, :2], start, goal).min() < NEAR:
            return True
    return False


def _usable(scene, p: np.ndarray) -> bool:
    return (
        bool(scene.inside_bounds(p, margin=ROBOT_RADIUS))
        and float(scene.static_clearance(p)) >= ROBOT_RADIUS + CLEAR
    )


def draw_scenarios(scene, n_pairs: int, seeds=(0,), time_limit: float = 20.0) -> list[Scenario]:
    """The scenarios of the module docstring: ``n_pairs`` pairs for each seed of ``seeds``."""
    if n_pairs < 0:
        raise ValueError(f"n_pairs must be >= 0; got {n_pairs!r}")
    u, w, (u_lo, u_hi), (w_lo, w_hi) = flow_axes(scene)
    t_lo = scene.crowd.t_first + MARGIN_T
    t_hi = scene.crowd.t_last - time_limit - MARGIN_T
    if t_hi <= t_lo:
        raise ValueError(
            f"time_limit {time_limit:g} s is too long for the {scene.name} recording "
            f"({scene.crowd.t_last - scene.crowd.t_first:g} s, {MARGIN_T:g} s margins)"
        )
    out = []
    for seed in seeds:
        for i in range(n_pairs):
            rng = np.random.default_rng([int(seed), i])
            chosen = None
            for _ in range(MAX_DRAWS):
                flip = rng.random() < 0.5
                ws, wg = (w_lo + EDGE, w_hi - EDGE)[:: -1 if flip else 1]
                us = rng.uniform(u_lo + END, u_hi - END)
                ug = float(np.clip(us + rng.uniform(-SPREAD, SPREAD), u_lo, u_hi))
                t0 = float(np.round(rng.uniform(t_lo, t_hi), 1))
                start = us * u + ws * w
                goal = ug * u + wg * w
                if np.linalg.norm(goal - start) < MIN_LENGTH:
                    continue
                if not (_usable(scene, start) and _usable(scene, goal)):
                    continue
                chosen = (start, goal, t0)
                if _someone_near(scene, start, goal, t0):
                    break
            if chosen is None:
                raise ValueError(
                    f"scene {scene.name!r} pair {i} seed {seed}: no start/goal clear of the "
                    f"obstacles in {MAX_DRAWS} draws"
                )
            start, goal, t0 = chosen
            out.append(
                Scenario(
                    scene=scene.name,
                    pair=i,
                    seed=int(seed),
                    start=(round(float(start[0]), 3), round(float(start[1]), 3)),
                    goal=(round(float(goal[0]), 3), round(float(goal[1]), 3)),
                    t0=t0,
                    planner_seed=1000 * int(seed) + i,
                )
            )
    return out
