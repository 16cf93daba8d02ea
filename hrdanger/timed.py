"""Danger in time as well as in space (method §5b, beyond the paper).

The paper's danger index is the probability that the person comes near a point at *some* time:
a space-time edge that crosses a person's path long after they passed costs as much as one that
meets them, and a waiting edge (no spatial length) gets the index of one point, so waiting in a
person's path is nearly free. This module gives

- the **timed danger index** of a space-time sample ``(q, tau)`` (``q`` in the human frame,
  ``tau`` the time since the observation) under a :class:`~hrdanger.models.TimedStochasticModel`:
  the probability that the person is within ``eps`` of ``q`` at ``tau``,

      DI_T(q, tau) = P(|p_ln - q_ln| <= eps) P(|p_lt - q_lt| <= eps),
      p_ln ~ N(v_ln tau, var_ln(tau)),  p_lt ~ N(0, var_lt(tau)),

  a product of two tail-safe interval masses (:mod:`hrdanger.special`), 0 for ``tau < 0`` (the
  prediction starts at the observation) and, in a path index, beyond the prediction horizon;
- the **space-time sampling** of an edge: samples no farther apart than ``ds`` in space and
  ``ds / v_ref`` in time, i.e. ``N = 1 + ceil(max(L, v_ref |dt|) / ds)`` points uniformly along
  the edge (the max metric ``L_st = max(L, v_ref |dt|)``). With ``v_ref`` the robot's speed limit
  every feasible edge (``L <= v_ref dt``) gets ``1 + ceil(v_ref dt / ds)`` samples: the count
  depends on the duration only, so standing still and walking accrue the same index per second
  of exposure, and standing in harm's way is never cheaper per second than walking through it;
- the **path index** in space-time: the timed model sums ``DI_T`` over those samples; the
  untimed models (SM, GMR, GMM), whose index does not depend on time, scale their spatial PDI
  to the space-time length (:func:`spacetime_scale`);
- the **timed gate**: per (edge, human) pair, the axis-aligned box in the human frame that holds
  every ``n_sigma`` box of the person's position over the edge's time span; a pair whose segment
  misses it has every sample beyond ``n_sigma`` standard deviations of one coordinate, so its
  index is below ``N Q(n_sigma)`` (``Q`` the normal tail; ``< 1e-6`` at the default
  ``n_sigma = 6`` for up to 1,000 samples).

Time units are seconds, lengths metres; shapes are given per function.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from hrdanger.danger import (
    DEFAULT_DS,
    DEFAULT_EPS,
    DEFAULT_N_MAX,
    blocked_sample_sum,
    union_probability,
)
from hrdanger.models import StochasticModel, TimedStochasticModel, model_kind
from hrdanger.numerics import even_batch
from hrdanger.regions import DEFAULT_HORIZON, region_polygon, segment_hits_polygon_xy
from hrdanger.special import centred_interval, normal_interval
from hrdanger.validation import check_finite, check_last_dim, check_option, check_positive

__all__ = [
    "DEFAULT_V_REF",
    "SAMPLINGS",
    "gmm_density_at",
    "TIMED_GATE_SIGMA",
    "spacetime_sample_count",
    "spacetime_scale",
    "timed_box",
    "timed_danger_index",
    "timed_path_danger_index",
    "timed_pdi_sum",
    "timed_point_danger",
    "timed_region_extent",
]

#: The reference speed of the space-time sampling [m/s]: the robot's speed limit (method §10),
#: so that every feasible edge is sampled every ``ds / v_ref`` = 0.05 s and <= ``ds`` in space.
DEFAULT_V_REF = 2.0
#: How a space-time edge is sampled: along its space-time length (default) or, as the paper,
#: along its spatial projection only.
SAMPLINGS = ("spacetime", "spatial")
#: Half-width of the timed gate's boxes in standard deviations (module docstring).
TIMED_GATE_SIGMA = 6.0

# (3 +- sqrt 3) / 6: where the cubic (k - 1) k (2k - 1) of the SM's closed form has its local
# extrema; above the larger one the lateral variance increases with k
_K_TURN = (3.0 + np.sqrt(3.0)) / 6.0
_K_PEAK = (3.0 - np.sqrt(3.0)) / 6.0
_CUBIC_MAX = float((_K_PEAK - 1.0) * _K_PEAK * (2.0 * _K_PEAK - 1.0))  # 0.0962, its local max


def _check_timed(model):
    if not isinstance(model, TimedStochasticModel):
        raise TypeError(f"model must be a TimedStochasticModel, got {type(model).__name__}")


# ---------------------------------------------------------------------------------------------
# Point index
# ---------------------------------------------------------------------------------------------
def timed_point_danger(model: TimedStochasticModel, q_ln, q_lt, tau, eps):
    """Unchecked ``DI_T(q, tau)`` (module docstring), broadcasting ``(...)`` arrays.

    ``P(|p_ln - q_ln| <= eps)`` under ``N(v_ln tau, var_ln(tau))`` times
    ``P(|p_lt - q_lt| <= eps)`` under ``N(0, var_lt(tau))``; 0 where ``tau < 0``.
    """
    mean, var_ln = model.longitudinal_mean_var(jnp.maximum(tau, 0.0))
    var_lt = model.lateral_variance_at(jnp.maximum(tau, 0.0))
    p_ln = normal_interval(q_ln - eps, q_ln + eps, mean, var_ln)
    p_lt = centred_interval(q_lt, eps, var_lt)
    return jnp.where(tau >= 0.0, p_ln * p_lt, 0.0)


def timed_danger_index(model: TimedStochasticModel, q, tau, eps=DEFAULT_EPS):
    """Timed danger index of space-time samples: the probability that the person is within
    ``eps`` of ``q`` (per coordinate, the box of method §5) at ``tau`` seconds after the
    observation.

    Args:
      model: a :class:`~hrdanger.models.TimedStochasticModel`.
      q: ``(..., 2)`` positions ``(q_ln, q_lt)`` in the human frame [m].
      tau: ``(...)`` times since the observation [s]; 0 danger where negative.
      eps: vicinity half-width [m] (> 0).

    Returns:
      ``(...)`` indices in ``[0, 1]``.
    """
    _check_timed(model)
    check_last_dim("q", q, 2)
    check_finite("q", q)
    check_finite("tau", tau)
    check_positive("eps", eps)
    q = jnp.asarray(q)
    tau = jnp.asarray(tau, q.dtype)
    return _timed_danger_index_jit(model, q, tau, jnp.asarray(eps, q.dtype))


@jax.jit
def _timed_danger_index_jit(model, q, tau, eps):
    shape = jnp.broadcast_shapes(q.shape[:-1], tau.shape)
    q, tau = jnp.broadcast_to(q, shape + (2,)), jnp.broadcast_to(tau, shape)
    return even_batch(
        lambda q_ln, q_lt, tau: timed_point_danger(model, q_ln, q_lt, tau, eps),
        q[..., 0],
        q[..., 1],
        tau,
        scalars=(eps,),
        elementwise=True,
    )


# ---------------------------------------------------------------------------------------------
# Space-time sampling
# ---------------------------------------------------------------------------------------------
def _xp(*xs):
    """NumPy for host arrays and numbers, ``jax.numpy`` as soon as one input is a JAX array or
    tracer: a planner computes the sampling of every batch on the host, where an eager JAX call
    would compile for each new batch size."""
    return jnp if any(isinstance(x, jax.Array | jax.core.Tracer) for x in xs) else np


def spacetime_sample_count(length, duration, ds, v_ref=DEFAULT_V_REF):
    """``N = 1 + ceil(max(L, v_ref |dt|) / ds)``: samples no farther apart than ``ds`` in space
    and ``ds / v_ref`` in time (uncapped; ``(...)`` arrays)."""
    xp = _xp(length, duration, ds, v_ref)
    span = xp.maximum(length, v_ref * xp.abs(duration))
    return 1.0 + xp.ceil(span / ds)


def spacetime_scale(kind: str, length, duration, ds, n_max: int, v_ref=DEFAULT_V_REF):
    """Factor that turns an untimed model's spatial PDI into its space-time PDI (``(...)``).

    The untimed indices do not depend on time, so the sum over the ``N_st`` space-time samples
    of an edge is ``N_st`` times the mean index along its spatial segment; the mean is taken
    over the paper's spatial samples (``N_sp = min(1 + ceil(L / ds), n_max)``, spacing <= ds):
    ``PDI_st = (N_st / N_sp) PDI_sp`` for SM, GMR and the GMM's sums (``pdi="conditional"``,
    ``"box"``). A waiting edge (``L = 0``, ``N_sp = 1``) gets ``N_st DI(q)``, and an edge at
    ``v_ref`` or faster gets the paper's PDI exactly. ``kind="line"``, the GMM with the paper's
    line integral of the density (``pdi="line"``): the factor is the length ratio ``L_st / L``
    (1 where ``L = 0``: the caller adds the point term, the density at the point times
    ``L_st``). NumPy in, NumPy out (JAX in, JAX out).
    """
    xp = _xp(length, duration, ds, v_ref)
    span = xp.maximum(length, v_ref * xp.abs(duration))
    if kind == "line":
        pos = length > 0
        return xp.where(pos, span / xp.where(pos, length, 1.0), 1.0)
    n_sp = xp.clip(1.0 + xp.ceil(length / ds), 1.0, float(n_max))
    return (1.0 + xp.ceil(span / ds)) / n_sp


def timed_pdi_sum(
    model: TimedStochasticModel,
    a_ln,
    a_lt,
    b_ln,
    b_lt,
    tau_a,
    tau_b,
    eps,
    ds,
    v_ref,
    horizon,
    n_max: int,
    combine_axis=None,
):
    """``(N / N_used) sum_{i < N_used} DI_T(x_i, tau_i)`` along space-time segments.

    ``x_i = a + s_i (b - a)``, ``tau_i = tau_a + s_i (tau_b - tau_a)``, ``s_i = i / (N_used - 1)``,
    ``N`` from :func:`spacetime_sample_count`, ``N_used = min(N, n_max)``; samples past
    ``horizon`` count 0 (the prediction's horizon). Past the cap the edge is sampled more
    coarsely and the sum rescaled, so that it stays an estimate of the same quantity (a long
    waiting edge keeps costing more than a short one). The sample loop is the one of
    :func:`hrdanger.danger.pdi_points_sum`: static bounds, blocks skipped past the batch's
    largest ``N_used``.

    Args:
      a_ln, a_lt, b_ln, b_lt: ``(...)`` human-frame end points [m].
      tau_a, tau_b: ``(...)`` their times since the observation [s].
      combine_axis: if given, the samples' indices are combined over this axis of the batch as
        the union ``1 - prod (1 - DI)`` (:func:`hrdanger.danger.union_probability`).

    Returns:
      ``(...)`` path danger (``combine_axis`` removed when given).
    """
    d_ln, d_lt = b_ln - a_ln, b_lt - a_lt
    sq = d_ln * d_ln + d_lt * d_lt
    pos = sq > 0
    length = jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
    d_tau = tau_b - tau_a
    n_true = spacetime_sample_count(length, d_tau, ds, v_ref)
    n = jnp.clip(n_true, 1.0, float(n_max))
    step = 1.0 / jnp.maximum(n - 1.0, 1.0)
    n_hi = jnp.max(n, initial=0.0)
    block = min(n_max, 4)

    def slot(i, total):
        s = i * step
        tau = tau_a + s * d_tau
        di = timed_point_danger(model, a_ln + s * d_ln, a_lt + s * d_lt, tau, eps)
        di = jnp.where((i < n) & (tau <= horizon), di, 0.0)
        if combine_axis is not None:
            di = union_probability(di, combine_axis)
        return total + di

    scale = n_true / n
    if combine_axis is not None:
        shape = n.shape[:combine_axis] + n.shape[combine_axis + 1 :]
        # the scale of an edge is the same for each of its humans
        scale = jnp.max(scale, axis=combine_axis)
    else:
        shape = n.shape
    return scale * blocked_sample_sum(slot, n_hi, block, n_max, jnp.zeros(shape, a_ln.dtype))


def timed_path_danger_index(
    model: TimedStochasticModel,
    a,
    b,
    tau_a,
    tau_b,
    eps=DEFAULT_EPS,
    ds=DEFAULT_DS,
    v_ref=DEFAULT_V_REF,
    horizon=None,
    n_max: int = DEFAULT_N_MAX,
):
    """Timed path danger index of straight space-time segments (module docstring).

    ``PDI_T = (N / N_used) sum_i DI_T(x_i, tau_i)`` over ``N = 1 + ceil(max(|b - a|, v_ref
    |tau_b - tau_a|) / ds)`` samples uniformly spaced in space and time (``N_used = min(N,
    n_max)``); samples after ``horizon`` (``None``: no limit) count 0.

    Args:
      model: a :class:`~hrdanger.models.TimedStochasticModel`.
      a, b: ``(..., 2)`` end points in the human frame [m]; broadcast together.
      tau_a, tau_b: ``(...)`` their times since the observation [s].
      eps: vicinity half-width [m] (> 0); ``ds``: spacing [m] (> 0); ``v_ref``: speed that
        turns time into length [m/s] (> 0).
      n_max: static cap on the samples evaluated per segment.

    Returns:
      ``(...)`` indices ``>= 0``.
    """
    _check_timed(model)
    for name, x in (("a", a), ("b", b)):
        check_last_dim(name, x, 2)
        check_finite(name, x)
    for name, x in (("tau_a", tau_a), ("tau_b", tau_b)):
        check_finite(name, x)
    check_positive("eps", eps)
    check_positive("ds", ds)
    check_positive("v_ref", v_ref)
    if horizon is None:
        horizon = np.inf
    else:
        check_positive("horizon", horizon)
    a, b = jnp.broadcast_arrays(jnp.asarray(a), jnp.asarray(b))
    dtype = a.dtype
    tau_a, tau_b = jnp.broadcast_arrays(jnp.asarray(tau_a, dtype), jnp.asarray(tau_b, dtype))
    return _timed_pdi_jit(model, a, b, tau_a, tau_b, eps, ds, v_ref, horizon, n_max=int(n_max))


@functools.partial(jax.jit, static_argnames=("n_max",))
def _timed_pdi_jit(model, a, b, tau_a, tau_b, eps, ds, v_ref, horizon, n_max: int):
    shape = jnp.broadcast_shapes(a.shape[:-1], tau_a.shape)
    a = jnp.broadcast_to(a, shape + (2,))
    b = jnp.broadcast_to(b, shape + (2,))
    tau_a, tau_b = jnp.broadcast_to(tau_a, shape), jnp.broadcast_to(tau_b, shape)

    def run(a_ln, a_lt, b_ln, b_lt, tau_a, tau_b):
        return timed_pdi_sum(
            model, a_ln, a_lt, b_ln, b_lt, tau_a, tau_b, eps, ds, v_ref, horizon, n_max
        )

    ends = (a[..., 0], a[..., 1], b[..., 0], b[..., 1], tau_a, tau_b)
    return even_batch(run, *ends, scalars=(eps, ds, v_ref, horizon))


# ---------------------------------------------------------------------------------------------
# The timed gate
# ---------------------------------------------------------------------------------------------
def _lateral_var_upper(sm: StochasticModel, tau_hi):
    """An upper bound of the SM's floored lateral variance over ``tau`` in ``[0, tau_hi]``.

    ``sigma_p^2(k) = dt^4 s2 (k-1) k (2k-1) / 6 + s2_v0 (k dt)^2`` increases for
    ``k >= (3 + sqrt 3) / 6``; below, its cubic part is at most its local maximum 0.0962 (at
    ``k = (3 - sqrt 3) / 6``), so the bound is ``max(sigma_p^2(max(k, k_turn)), that maximum
    plus the s2_v0 term at k_turn)``.
    """
    k = jnp.maximum(tau_hi / sm.dt, _K_TURN)
    early = sm.dt**4 * sm.sigma2_lt * _CUBIC_MAX / 6.0 + sm.sigma2_v0 * (_K_TURN * sm.dt) ** 2
    return jnp.maximum(jnp.maximum(sm.position_variance_steps(k), early), sm.var_min)


def timed_box(model: TimedStochasticModel, tau_lo, tau_hi, eps, n_sigma=TIMED_GATE_SIGMA):
    """Human-frame box ``[ln_lo, ln_hi] x [-lt_half, lt_half]`` that holds, for every ``tau`` in
    ``[tau_lo, tau_hi]`` (``0 <= tau_lo <= tau_hi``), the points within ``eps`` of the
    ``n_sigma`` box around the person's mean position at ``tau``: a sample outside it has one
    coordinate's interval beyond ``n_sigma`` standard deviations, an index below the normal
    tail ``Q(n_sigma)``. Both spreads grow with ``tau`` (the lateral one after its first
    step, bounded by :func:`_lateral_var_upper`), so its value at ``tau_hi`` bounds the span;
    the longitudinal limits ``v tau -+ n sigma_v tau`` are linear in ``tau`` (the floor
    ``sqrt(var_min)`` added to them), so their extremes are at the span's ends.

    Returns ``ln_lo, ln_hi, lt_half``, ``(...)`` each.
    """
    v, s_v = model.sm.v_ln, model.sigma_v
    floor = n_sigma * jnp.sqrt(model.sm.var_min) + eps
    slow = v - n_sigma * s_v
    ln_lo = jnp.minimum(slow * tau_lo, slow * tau_hi) - floor
    ln_hi = jnp.maximum((v + n_sigma * s_v) * tau_hi, (v + n_sigma * s_v) * tau_lo) + floor
    sd_lt = jnp.sqrt(_lateral_var_upper(model.sm, tau_hi))
    return ln_lo, ln_hi, n_sigma * sd_lt + eps


def timed_region_extent(
    model: TimedStochasticModel, horizon=DEFAULT_HORIZON, eps=DEFAULT_EPS, n_sigma=TIMED_GATE_SIGMA
):
    """The box of :func:`timed_box` over the whole prediction ``[0, horizon]``: outside it the
    timed index is below ``Q(n_sigma)`` at every time, so a planner's coarse gate (a circle)
    around it drops no pair that matters. Returns floats ``ln_lo, ln_hi, lt_half``."""
    _check_timed(model)
    lo, hi, half = timed_box(model, 0.0, float(horizon), float(eps), float(n_sigma))
    return float(lo), float(hi), float(half)


def segment_hits_box(a_ln, a_lt, b_ln, b_lt, ln_lo, ln_hi, lt_half):
    """Whether segments meet the boxes ``[ln_lo, ln_hi] x [-lt_half, lt_half]`` (separating
    axes: the box's two axes and the segment's normal; touching counts), elementwise."""
    dx, dy = b_ln - a_ln, b_lt - a_lt
    sep = (jnp.maximum(a_ln, b_ln) < ln_lo) | (jnp.minimum(a_ln, b_ln) > ln_hi)
    sep = sep | (jnp.maximum(a_lt, b_lt) < -lt_half) | (jnp.minimum(a_lt, b_lt) > lt_half)
    left = jnp.ones(jnp.shape(sep), bool)
    right = jnp.ones(jnp.shape(sep), bool)
    for cx, cy in ((ln_lo, -lt_half), (ln_hi, -lt_half), (ln_hi, lt_half), (ln_lo, lt_half)):
        side = dx * (cy - a_lt) - dy * (cx - a_ln)
        left = left & (side > 0)
        right = right & (side < 0)
    return ~(sep | left | right)


def timed_pair_gate(model, a_ln, a_lt, b_ln, b_lt, tau_a, tau_b, eps, horizon, n_sigma):
    """``(...)`` bool: the pair may have an index above ``N Q(n_sigma)``: its time span meets
    ``[0, horizon]`` and its segment meets :func:`timed_box` over that span (``tau_a <= tau_b``)."""
    lo_t = jnp.maximum(tau_a, 0.0)
    hi_t = jnp.minimum(tau_b, horizon)
    ln_lo, ln_hi, half = timed_box(model, lo_t, jnp.maximum(hi_t, lo_t), eps, n_sigma)
    return (hi_t >= lo_t) & segment_hits_box(a_ln, a_lt, b_ln, b_lt, ln_lo, ln_hi, half)


def check_sampling(sampling: str) -> None:
    """``ValueError`` naming ``sampling`` unless it is one of :data:`SAMPLINGS`."""
    check_option("sampling", sampling, SAMPLINGS)


def is_timed(model) -> bool:
    """True for a :class:`~hrdanger.models.TimedStochasticModel`; other models go through
    :func:`~hrdanger.models.model_kind` (which raises for unknown types)."""
    if isinstance(model, TimedStochasticModel):
        return True
    model_kind(model)
    return False


# ---------------------------------------------------------------------------------------------
# The GMM's point term (waiting edges under space-time sampling)
# ---------------------------------------------------------------------------------------------
def gmm_density_at(
    model, points, humans, eps=DEFAULT_EPS, combine="union", horizon=DEFAULT_HORIZON
):
    """``(E,)`` the combined GMM danger density at world points: the integrand, per metre, of
    the engine's GMM path danger (method §5), so that a waiting edge at ``q`` gets
    ``L_st`` times it under space-time sampling (:func:`spacetime_scale`).

    Per person ``h`` whose future region holds ``q``: ``f_h`` the GMM density at ``q`` in their
    frame. ``"union"``: ``sum_h f_h - (sum_h p_h - U(p)) / (2 eps)^2`` with ``p_h = min((2 eps)^2
    f_h, 1)`` and ``U`` the union of :func:`~hrdanger.danger.union_probability` (the engine's
    overlap correction, at one point); ``"sum"``: ``sum_h f_h``; ``"mean"``: that over ``H``.

    Args:
      model: a :class:`~hrdanger.models.GMM`.
      points: ``(E, 2)`` world positions; ``humans``: ``(H, 3)`` poses ``(x, y, theta)``.
    """
    if model_kind(model) != "gmm":
        raise TypeError(f"model must be a GMM, got {type(model).__name__}")
    if model.pdi != "line":
        raise ValueError(
            "gmm_density_at is the integrand of the line-integral PDI: model.pdi must be "
            f"'line', got {model.pdi!r} (the other GMM indices are sums over sample points)"
        )
    check_last_dim("points", points, 2)
    check_last_dim("humans", humans, 3)
    check_finite("points", points)
    check_finite("humans", humans)
    check_positive("eps", eps)
    check_option("combine", combine, ("union", "sum", "mean"))
    points, humans = jnp.asarray(points), jnp.asarray(humans)
    return _gmm_density_jit(model, points, humans, eps, horizon, combine=combine)


@functools.partial(jax.jit, static_argnames=("combine",))
def _gmm_density_jit(model, points, humans, eps, horizon, combine):
    poly = region_polygon(model, horizon).astype(points.dtype)
    c, s = jnp.cos(humans[:, 2]), jnp.sin(humans[:, 2])
    dx = points[:, None, 0] - humans[None, :, 0]
    dy = points[:, None, 1] - humans[None, :, 1]
    q_ln, q_lt = c * dx + s * dy, -s * dx + c * dy  # (E, H)
    inside = segment_hits_polygon_xy(q_ln, q_lt, q_ln, q_lt, poly)
    f = jnp.where(inside, model.pdf(jnp.stack([q_ln, q_lt], -1)), 0.0)
    total = jnp.sum(f, axis=1)
    if combine == "sum":
        return total
    if combine == "mean":
        return total / humans.shape[0]
    area = (2.0 * eps) ** 2
    p = jnp.minimum(area * f, 1.0)
    return jnp.maximum(total - (jnp.sum(p, axis=1) - union_probability(p, axis=1)) / area, 0.0)
