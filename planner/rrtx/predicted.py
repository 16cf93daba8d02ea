"""People as space-time obstacles along a constant-velocity prediction (the ``rrtx-cv`` baseline).

The classic predict-then-plan baseline: each sensed person, observed at pose ``(x, y, theta)``
with velocity ``v``, is predicted to walk on at ``v`` for ``horizon`` seconds (3 s in the
benchmark), keeping their heading; their 0.5 m x 0.3 m rectangle sweeps space-time along that
line and blocks a space-time edge only where the robot, moving at constant velocity along the
edge, would meet it *at the same time*. Beyond the horizon the person blocks nothing (their
prediction ends; the next observation renews it).

The test is exact: in the person's moving frame the robot's relative motion over the edge's time
overlap with ``[0, horizon]`` is again a straight segment, ``r(tau) = robot(tau) - v tau``, and
the edge meets the moving rectangle inflated by the robot radius exactly when that segment meets
the observed rectangle so inflated (:func:`planner.obstacles.human_pair_hits`, the same test as
the static blocking).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.obstacles import HumanRect, human_pair_hits

__all__ = ["moving_pair_hits", "swept_circle"]


def moving_pair_hits(
    a: np.ndarray,
    b: np.ndarray,
    tau_a: np.ndarray,
    tau_b: np.ndarray,
    which: np.ndarray,
    humans: Sequence[HumanRect],
    velocity: np.ndarray,
    horizon: float,
    margin: float,
) -> np.ndarray:
    """Whether a robot moving from ``a`` at time ``tau_a`` to ``b`` at ``tau_b`` (constant
    velocity; times after the observation, ``tau_a <= tau_b``) comes within ``margin`` of the
    rectangle of person ``which[i]`` walking at ``velocity[which[i]]`` during ``[0, horizon]``.

    Args:
      a, b: ``(k, 2)`` segment ends; tau_a, tau_b: ``(k,)``.
      which: ``(k,)`` indices into ``humans`` (their observed rectangles) and ``velocity (H, 2)``.

    Returns:
      ``(k,)`` bool. A pair whose time span misses ``[0, horizon]`` is never a hit; a
      zero-duration segment (``tau_a == tau_b``) is tested as the point where it is.
    """
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    tau_a = np.asarray(tau_a, dtype=float).reshape(-1)
    tau_b = np.asarray(tau_b, dtype=float).reshape(-1)
    which = np.asarray(which, dtype=np.int64).reshape(-1)
    out = np.zeros(which.size, dtype=bool)
    if which.size == 0:
        return out
    lo = np.maximum(tau_a, 0.0)
    hi = np.minimum(tau_b, float(horizon))
    live = lo <= hi
    if not np.any(live):
        return out
    span = tau_b - tau_a
    safe = np.where(span > 0, span, 1.0)
    s_lo = np.where(span > 0, (lo - tau_a) / safe, 0.0)
    s_hi = np.where(span > 0, (hi - tau_a) / safe, 0.0)
    v = np.asarray(velocity, dtype=float).reshape(-1, 2)[which]
    r_lo = a + s_lo[:, None] * (b - a) - v * lo[:, None]
    r_hi = a + s_hi[:, None] * (b - a) - v * hi[:, None]
    idx = np.flatnonzero(live)
    out[idx] = human_pair_hits(r_lo[idx], r_hi[idx], which[idx], humans, margin)
    return out


def swept_circle(human: HumanRect, velocity: np.ndarray, horizon: float):
    """A circle ``(centre (2,), radius)`` holding the rectangle wherever it is in
    ``[0, horizon]`` (for pre-selecting edges)."""
    c, r = human.bounding_circle()
    d = np.asarray(velocity, dtype=float) * float(horizon)
    return c + 0.5 * d, r + 0.5 * float(np.hypot(*d))
