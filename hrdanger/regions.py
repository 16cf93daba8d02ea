"""Future position regions (method §5) and the segment test that gates the danger.

The region ``R(q_h, theta_h)`` is the convex hull of the positions whose lateral coordinate is
within ``n_sigma`` standard deviations of the model's mean, for ``p_ln`` in ``[0, v_ln T_R]``.
In the human frame it depends only on the model and the horizon, so it is built once per call
and every (segment, human) pair is tested against it after moving the segment into that
human's frame.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hrdanger.frames import from_human_frame
from hrdanger.models import lateral_mean_var, model_kind
from hrdanger.validation import check_finite, check_last_dim, check_option, check_positive

DEFAULT_HORIZON = 4.0
DEFAULT_REGION_SPEED = 1.2
REGION_SAMPLES = 16


DEFAULT_REGION_VARIANCE = "total"


def region_mean_var(model, p_ln, variance: str = DEFAULT_REGION_VARIANCE):
    """Mean and variance of the lateral position that shape the region (method §5 choice).

    SM: mean 0 and ``lateral_variance``; GMR/MixtureGMR: the GMR mean path with the law-of-total-
    variance variance (default, ``"total"``) or Calinon's ``sum beta^2 shat^2`` (``"calinon"``);
    GMM: the GMR of that GMM.

    Why ``"total"`` by default (a change of method §5's choice, docs/engine.md): Calinon's summary
    ignores the spread between the components' means, so for the class-weighted GMR of straight,
    rightward and leftward walkers its 3-sigma band stays near the straight path and misses the
    turning branches (on Hotel it holds 67 % of true positions at 1 s and 25 % at 4 s, against
    100 % and 57 % with the total variance; docs/results/evaluation.md). The gate would then
    zero the danger of a person about to turn.
    """
    return lateral_mean_var(model, p_ln, variance)


def _cross(o, a, b):
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def _chain_hull(points, keep_sign: float):
    """Hull chain of x-monotone points ``(n, 2)``: non-hull points become repeats of the last
    hull point before them, so the output keeps the static shape ``(n, 2)``.

    A point is dropped when it lies strictly on the wrong side of a chord between a point
    before and a point after it (O(n^3), n is small and fixed).
    """
    n = points.shape[0]
    j = jnp.arange(n)
    pj = points[:, None, None, :]
    pi = points[None, :, None, :]
    pk = points[None, None, :, :]
    c = _cross(pj, pk, pi) * keep_sign  # (j, i, k)
    order = (j[:, None, None] < j[None, :, None]) & (j[None, :, None] < j[None, None, :])
    on_hull = ~jnp.any(order & (c > 0), axis=(0, 2))
    last = jax.lax.cummax(jnp.where(on_hull, j, 0))
    return points[last]


def region_polygon(
    model,
    horizon=DEFAULT_HORIZON,
    *,
    v_ln=None,
    n_sigma: float = 3.0,
    variance: str = DEFAULT_REGION_VARIANCE,
    n: int = REGION_SAMPLES,
):
    """Human-frame future position region as a convex polygon.

    Args:
      model: any hrdanger model.
      horizon: ``T_R`` [s].
      v_ln: speed that turns the horizon into a length ``v_ln T_R``; defaults to the SM's own
        ``v_ln``, and to 1.2 m/s (the paper's walking speed) for GMM/GMR models.
      n_sigma: half-width of the band in standard deviations (paper: 3).
      variance: GMR summary variance, ``"total"`` (default) or ``"calinon"`` (the paper's);
        see :func:`region_mean_var`.
      n: samples along ``ln`` per side (static).

    Returns:
      ``(2 n, 2)`` counter-clockwise vertices ``(q_ln, q_lt)``; repeated vertices pad the
      polygon to a fixed size.
    """
    check_option("variance", variance, ("calinon", "total"))
    if v_ln is None:
        v_ln = model.v_ln if model_kind(model) == "sm" else DEFAULT_REGION_SPEED
    horizon = jnp.asarray(horizon)
    if not jnp.issubdtype(horizon.dtype, jnp.floating):
        horizon = horizon.astype(jnp.result_type(float))
    dtype = horizon.dtype
    length = jnp.asarray(v_ln, dtype) * horizon
    p_ln = length * jnp.linspace(0.0, 1.0, n, dtype=dtype)
    mean, var = region_mean_var(model, p_ln, variance)
    half = n_sigma * jnp.sqrt(var)
    lower = jnp.stack([p_ln, mean - half], -1)
    upper = jnp.stack([p_ln, mean + half], -1)
    lower = _chain_hull(lower, keep_sign=1.0)  # drop points above a chord
    upper = _chain_hull(upper[::-1], keep_sign=1.0)  # right-to-left: drop points below a chord
    return jnp.concatenate([lower, upper], axis=0)


def future_region(
    model,
    pose,
    horizon=DEFAULT_HORIZON,
    *,
    v_ln=None,
    n_sigma: float = 3.0,
    variance: str = DEFAULT_REGION_VARIANCE,
):
    """Future position region ``R(q_h, theta_h)`` in the world frame (method §5).

    Args:
      model: any hrdanger model.
      pose: ``(..., 3)`` human poses ``(x, y, theta)``.
      horizon: ``T_R`` [s] (> 0).

    Returns:
      ``(..., M, 2)`` counter-clockwise polygon vertices (``M = 32``; repeats pad it).
    """
    check_last_dim("pose", pose, 3)
    check_finite("pose", pose)
    check_positive("horizon", horizon)
    poly = region_polygon(model, horizon, v_ln=v_ln, n_sigma=n_sigma, variance=variance)
    pose = jnp.asarray(pose)
    return from_human_frame(poly.astype(pose.dtype), pose[..., None, :])


def segment_hits_polygon(a, b, poly):
    """Whether segments ``a -> b`` meet a convex CCW polygon (Cyrus-Beck clipping).

    Args:
      a, b: ``(..., 2)`` end points, in the polygon's frame.
      poly: ``(M, 2)`` counter-clockwise vertices; repeated vertices are ignored.

    Returns:
      ``(...)`` booleans; touching the boundary counts as meeting.
    """
    return segment_hits_polygon_xy(a[..., 0], a[..., 1], b[..., 0], b[..., 1], poly)


def segment_hits_polygon_xy(ax, ay, bx, by, poly):
    """:func:`segment_hits_polygon` on separate coordinate arrays ``(...)``.

    Separating-axis test, division-free: a segment and a convex polygon are disjoint iff both
    end points lie strictly outside one edge's half-plane, or every vertex lies strictly on one
    side of the segment's line. A static loop over the ``M`` vertices keeps every operation
    elementwise on the batch, which XLA fuses into one vectorised pass. Repeated vertices give
    zero normals, which never separate.
    """
    m = poly.shape[0]
    dx, dy = bx - ax, by - ay
    separated = jnp.zeros(ax.shape, bool)
    all_left = jnp.ones(ax.shape, bool)
    all_right = jnp.ones(ax.shape, bool)
    for j in range(m):
        vx, vy = poly[j, 0], poly[j, 1]
        nx = -(poly[(j + 1) % m, 1] - vy)  # inward normal of a CCW edge
        ny = poly[(j + 1) % m, 0] - vx
        out_a = nx * (ax - vx) + ny * (ay - vy) < 0
        out_b = nx * (bx - vx) + ny * (by - vy) < 0
        separated = separated | (out_a & out_b)
        side = dx * (vy - ay) - dy * (vx - ax)
        all_left = all_left & (side > 0)
        all_right = all_right & (side < 0)
    return ~(separated | all_left | all_right)
