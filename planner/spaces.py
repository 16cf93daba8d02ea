"""State spaces of the planner: the plane and the space-time of method §8.

A space knows its states' dimension ``D``, how to sample, the length ``d(v, u)`` of the
trajectory from a state ``v`` to a state ``u`` closer to the goal (the direction of tree edges:
child to parent) and whether that trajectory is a feasible move. The RRTX code is the same for
both spaces and asks only these questions.

- ``Euclidean2D``: states ``(x, y)``; every move is feasible; ``d`` is the Euclidean length.
- ``SpaceTime``: states ``(x, y, t)`` with ``t`` the time on the planner's clock (method §8
  **choice**: absolute time, increasing towards the goal; the robot is at its own time, the
  graph covers a window of ``horizon`` seconds ahead of it). A move ``v -> u`` is feasible iff
  ``t_u > t_v`` and ``|q_u - q_v| <= v_max (t_u - t_v)``;
  ``d(v, u) = sqrt(|q_u - q_v|^2 + (c_t (t_u - t_v))^2)`` (``c_t`` = 1 m/s).

The ball queries of RRTX use the same metric on the scaled coordinates ``embed(x)``
(``(x, y, c_t t)`` in space-time), so the ball radius and ``d`` agree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from planner.arrays import row_norms
from planner.constants import HORIZON, V_MAX

__all__ = ["Euclidean2D", "SpaceTime"]


def _check_bounds(bounds) -> np.ndarray:
    b = np.asarray(bounds, dtype=float)
    if b.shape != (2, 2) or not np.all(np.isfinite(b)) or np.any(b[:, 0] >= b[:, 1]):
        raise ValueError(
            f"bounds must be ((x0, x1), (y0, y1)) with x0 < x1, y0 < y1; got {bounds!r}"
        )
    return b


class Euclidean2D:
    """The plane inside ``bounds = ((x0, x1), (y0, y1))``; the robot moves at ``v_max`` (m/s).

    ``v_max`` sets only how fast ``RRTX.move_robot`` advances along the path (2 m/s, method §10).
    """

    dim = 2
    is_spacetime = False

    def __init__(self, bounds: Sequence[Sequence[float]], v_max: float = V_MAX):
        self.bounds = _check_bounds(bounds)
        if not (np.isfinite(v_max) and v_max > 0):
            raise ValueError(f"v_max must be > 0, got {v_max!r}")
        self.v_max = float(v_max)

    # -- geometry -------------------------------------------------------------------------
    def spatial(self, x: np.ndarray) -> np.ndarray:
        """Spatial projection ``(..., 2)`` of states ``(..., D)``."""
        return np.asarray(x)[..., :2]

    def embed(self, x: np.ndarray) -> np.ndarray:
        """Coordinates in which the Euclidean distance is ``d`` (for the spatial index)."""
        return np.asarray(x, dtype=float)

    def distance(self, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Length ``d(v, u)`` of the straight move ``v -> u`` (``(..., D)`` -> ``(...)``)."""
        return row_norms(np.asarray(u, dtype=float) - np.asarray(v, dtype=float))

    def valid_move(self, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Whether the move ``v -> u`` is feasible (always, in the plane)."""
        shape = np.broadcast_shapes(np.shape(v)[:-1], np.shape(u)[:-1])
        return np.ones(shape, dtype=bool)

    def in_bounds(self, x: np.ndarray) -> np.ndarray:
        """Whether states ``(..., D)`` lie inside the bounds -> ``(...)`` bool."""
        q = self.spatial(np.asarray(x, dtype=float))
        return np.all((q >= self.bounds[:, 0]) & (q <= self.bounds[:, 1]), axis=-1)

    def measure(self) -> float:
        """Lebesgue measure of the space (the ``mu`` of the RRT* ball radius)."""
        return float(np.prod(self.bounds[:, 1] - self.bounds[:, 0]))

    gamma_factor = 1.5

    def default_gamma(self, factor: float | None = None) -> float:
        """Ball constant ``factor (2 (1 + 1/D) mu / zeta_D)^(1/D)``, the RRT* bound times
        ``factor`` (OMPL uses 1.1). **Choice**: 1.5 in the plane, where it reached a 0.2%-optimal
        path on the Hotel scene with about 6x fewer nodes than 1.1; 1.1 in space-time, where
        every edge near a pedestrian is re-costed each tick, so fewer edges is faster."""
        factor = self.gamma_factor if factor is None else factor
        d = self.dim
        zeta = math.pi ** (d / 2) / math.gamma(d / 2 + 1)
        return factor * (2.0 * (1.0 + 1.0 / d) * self.measure() / zeta) ** (1.0 / d)

    # -- sampling -------------------------------------------------------------------------
    def sample(self, rng: np.random.Generator, robot: np.ndarray, root: np.ndarray) -> np.ndarray:
        """A uniform random state (``robot`` and ``root`` only matter in space-time)."""
        return rng.uniform(self.bounds[:, 0], self.bounds[:, 1])

    def sample_many(
        self, rng: np.random.Generator, k: int, robot: np.ndarray, root: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``k`` uniform random states ``(k, D)`` and which are usable ``(k,)`` (all, here)."""
        return rng.uniform(self.bounds[:, 0], self.bounds[:, 1], (k, 2)), np.ones(k, bool)

    def informed_many(
        self,
        rng: np.random.Generator,
        k: int,
        focus_a: np.ndarray,
        focus_b: np.ndarray,
        c_best: float,
    ) -> np.ndarray:
        """``k`` states ``(k, 2)`` uniform in the informed set of Gammell et al. (2014): the
        ellipse ``{x : |x - a| + |x - b| <= c_best}`` (foci ``a``, ``b`` ``(2,)``, transverse
        diameter ``c_best``, conjugate diameter ``sqrt(c_best^2 - c_min^2)``, ``c_min =
        |b - a|``) intersected with the bounds.

        When the ellipse is smaller than the bounds it is sampled directly (a uniform point
        of the unit disc, scaled and rotated) and points outside the bounds are redrawn; when
        it is larger, the bounds are sampled and points outside the ellipse are redrawn (the
        cheaper rejection, as OMPL's informed sampler). Either way the result is uniform on
        the intersection, which is never empty: the bounds are convex and hold both foci, so
        they hold the segment between them, which the ellipse holds too. A ``c_best`` below
        ``c_min`` by rounding is taken as ``c_min`` (the ellipse is then that segment)."""
        a = np.asarray(focus_a, dtype=float).reshape(-1)
        b = np.asarray(focus_b, dtype=float).reshape(-1)
        if a.shape != (2,) or b.shape != (2,):
            raise ValueError(f"foci must be (x, y); got {focus_a!r}, {focus_b!r}")
        if not (np.all(self.in_bounds(a)) and np.all(self.in_bounds(b))):
            raise ValueError(f"foci must lie inside the bounds; got {a.tolist()}, {b.tolist()}")
        c_min = float(np.linalg.norm(b - a))
        if not (np.isfinite(c_best) and c_best >= c_min * (1.0 - 1e-9)):
            raise ValueError(
                f"c_best must be finite and >= the foci's distance {c_min!r}; got {c_best!r}"
            )
        k = int(k)
        if k < 0:
            raise ValueError(f"k must be >= 0, got {k!r}")
        c_best = max(float(c_best), c_min)
        r1 = 0.5 * c_best  # semi-axes
        r2 = 0.5 * math.sqrt(max(c_best * c_best - c_min * c_min, 0.0))
        center = 0.5 * (a + b)
        e1 = (b - a) / c_min if c_min > 0 else np.array([1.0, 0.0])
        # columns: the transverse and the conjugate axis, scaled by the semi-axes
        L = np.c_[e1 * r1, np.array([-e1[1], e1[0]]) * r2]
        from_disc = math.pi * r1 * r2 <= self.measure()
        out = np.empty((k, 2))
        got = 0
        for _ in range(10_000):
            if got == k:
                return out
            m = 2 * (k - got) + 8  # a few spare draws per round (most are kept)
            if from_disc:
                rho = np.sqrt(rng.uniform(0.0, 1.0, m))
                phi = rng.uniform(0.0, 2.0 * math.pi, m)
                X = center + np.c_[rho * np.cos(phi), rho * np.sin(phi)] @ L.T
                X = X[self.in_bounds(X)]
            else:
                X = rng.uniform(self.bounds[:, 0], self.bounds[:, 1], (m, 2))
                inside = self.distance(X, a) + self.distance(X, b) <= c_best
                X = X[inside]
            take = min(X.shape[0], k - got)
            out[got : got + take] = X[:take]
            got += take
        if got == k:
            return out
        raise RuntimeError(  # an ellipse of measure ~0 inside the bounds: c_best ~ c_min
            f"informed_many: could not draw {k} samples (c_best {c_best!r}, c_min {c_min!r})"
        )

    def steer(self, v: np.ndarray, u: np.ndarray, delta: float) -> np.ndarray:
        """Saturate ``v`` to within ``delta`` of ``u`` along the straight line (Alg 1)."""
        d = float(self.distance(v, u))
        if d <= delta:
            return v
        e_v, e_u = self.embed(v), self.embed(u)
        return self.unembed(e_u + (e_v - e_u) * (delta / d))

    def unembed(self, e: np.ndarray) -> np.ndarray:
        """Inverse of ``embed``: metric coordinates back to states."""
        return np.asarray(e, dtype=float)

    def interpolate(self, v: np.ndarray, u: np.ndarray, s: float) -> np.ndarray:
        """The state a fraction ``s`` of the way along the move ``v -> u``."""
        return np.asarray(v, dtype=float) + s * (np.asarray(u, dtype=float) - np.asarray(v))

    def __repr__(self) -> str:
        return f"Euclidean2D(bounds={self.bounds.tolist()}, v_max={self.v_max})"


class SpaceTime(Euclidean2D):
    """Space-time ``(x, y, t)`` of method §8, ``t`` on the planner's clock (absolute time).

    Args:
      bounds: spatial bounds ``((x0, x1), (y0, y1))``.
      horizon: the length of the time window the graph covers ahead of the robot (30 s,
        method §8 **choice**); it sets the measure of the space (the RRT* ball constant).
      v_max: speed limit (2 m/s).
      c_t: weight of time in the edge length (1 m/s, method §8 **choice**: waiting costs time).
      t_max: the former name of ``horizon`` (when the time counted down from it), accepted.
    """

    dim = 3
    is_spacetime = True
    gamma_factor = 1.1

    def __init__(
        self,
        bounds,
        horizon: float = HORIZON,
        v_max: float = V_MAX,
        c_t: float = 1.0,
        *,
        t_max: float | None = None,
    ):
        super().__init__(bounds, v_max=v_max)
        if t_max is not None:
            horizon = t_max
        if not (np.isfinite(horizon) and horizon > 0):
            raise ValueError(f"horizon must be > 0, got {horizon!r}")
        if not (np.isfinite(c_t) and c_t > 0):
            raise ValueError(f"c_t must be > 0, got {c_t!r}")
        self.horizon = float(horizon)
        self.c_t = float(c_t)

    @property
    def t_max(self) -> float:
        """The former name of :attr:`horizon`."""
        return self.horizon

    def embed(self, x: np.ndarray) -> np.ndarray:
        x = np.array(x, dtype=float)
        x[..., 2] *= self.c_t
        return x

    def unembed(self, e: np.ndarray) -> np.ndarray:
        """Inverse of ``embed``: ``(x, y, c_t t)`` back to ``(x, y, t)``."""
        x = np.array(e, dtype=float)
        x[..., 2] /= self.c_t
        return x

    def distance(self, v, u):
        return super().distance(self.embed(v), self.embed(u))

    def valid_move(self, v, u):
        v = np.asarray(v, dtype=float)
        u = np.asarray(u, dtype=float)
        dt = u[..., 2] - v[..., 2]
        dq = np.sqrt(np.sum((u[..., :2] - v[..., :2]) ** 2, axis=-1))
        return (dt > 0.0) & (dq <= self.v_max * dt)

    def in_bounds(self, x):
        """Spatially inside the bounds, at a finite time -> ``(...)`` bool (the time window is
        the planner's: it moves with the robot)."""
        x = np.asarray(x, dtype=float)
        return super().in_bounds(x) & np.isfinite(x[..., 2])

    def measure(self) -> float:
        return super().measure() * self.c_t * self.horizon

    def sample(self, rng, robot, root):
        """Uniform in space; the time uniform in ``[t_robot + |q - q_robot| / v_max,
        t_root - |q - q_root| / v_max]``, the states the robot can reach at ``v_max`` and
        from which ``root`` (the goal at the latest arrival time) is still reachable: Otte's
        rule, which draws ``t`` uniformly and redraws it in that interval when it falls
        outside. ``None`` when the interval is empty."""
        q = rng.uniform(self.bounds[:, 0], self.bounds[:, 1])
        u = rng.uniform(0.0, 1.0)
        lo = robot[2] + np.linalg.norm(q - robot[:2]) / self.v_max
        hi = root[2] - np.linalg.norm(q - root[:2]) / self.v_max
        if hi <= lo:
            return None
        return np.array([q[0], q[1], lo + u * (hi - lo)])

    def sample_many(self, rng, k, robot, root):
        """:meth:`sample` for ``k`` states at once: ``(k, 3)`` and ``(k,)`` bool, False where
        the time interval is empty (those rows are meaningless)."""
        q = rng.uniform(self.bounds[:, 0], self.bounds[:, 1], (k, 2))
        u = rng.uniform(0.0, 1.0, k)
        lo = robot[2] + np.linalg.norm(q - robot[:2], axis=1) / self.v_max
        hi = root[2] - np.linalg.norm(q - root[:2], axis=1) / self.v_max
        return np.c_[q, lo + u * (hi - lo)], hi > lo

    def informed_many(self, rng, k, focus_a, focus_b, c_best):
        """Not offered in space-time: the samples' times are already bounded by the cones of
        the states the robot can reach and that still reach the goal (:meth:`sample`)."""
        raise ValueError("informed sampling is planar only; SpaceTime bounds samples by cones")

    def __repr__(self) -> str:
        return (
            f"SpaceTime(bounds={self.bounds.tolist()}, horizon={self.horizon}, "
            f"v_max={self.v_max}, c_t={self.c_t})"
        )
