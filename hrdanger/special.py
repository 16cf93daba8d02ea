"""Normal-distribution interval masses that keep their precision in the tails."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.scipy.special import erfc

_INV_SQRT2 = 0.7071067811865476


def std_normal_interval(z_lo, z_hi):
    """``Phi(z_hi) - Phi(z_lo)`` for ``z_lo <= z_hi``, accurate in both tails (method §5).

    The interval is reflected so that its centre is non-negative, then
    ``0.5 (erfc(a / sqrt 2) - erfc(b / sqrt 2))`` with ``a = |c| - h``, ``b = |c| + h``. When both
    limits lie on the same side of the mean this is a difference of two small ``erfc`` values
    (full relative precision); when the interval straddles the mean the first term is in (1, 2]
    and the second in (0, 1), so no cancellation of two numbers near 1 happens either.
    """
    c = 0.5 * (z_lo + z_hi)
    h = 0.5 * (z_hi - z_lo)
    a = jnp.abs(c) - h
    b = jnp.abs(c) + h
    return 0.5 * (erfc(a * _INV_SQRT2) - erfc(b * _INV_SQRT2))


def normal_interval(lo, hi, mean, var):
    """``P(lo <= X <= hi)`` for ``X ~ N(mean, var)``, tail-safe; broadcasts."""
    inv_sd = jnp.reciprocal(jnp.sqrt(var))
    return std_normal_interval((lo - mean) * inv_sd, (hi - mean) * inv_sd)


def _erfcc_poly(t):
    """The exponent polynomial of Numerical Recipes' ``erfcc`` (:func:`_erfc_fast32`) in ``t``."""
    return -1.26551223 + t * (
        1.00002368
        + t
        * (
            0.37409196
            + t
            * (
                0.09678418
                + t
                * (
                    -0.18628806
                    + t
                    * (
                        0.27886807
                        + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))
                    )
                )
            )
        )
    )


def _erfc_fast32(x):
    """``erfc`` in float32 from Numerical Recipes' ``erfcc`` (Chebyshev fit, W. H. Press et al.):
    fractional error below 1.2e-7 everywhere, so it keeps float32's relative precision in the
    tail, at one ``exp`` and one division: about twice as fast as XLA's float32 ``erfc``."""
    z = jnp.abs(x)
    t = 1.0 / (1.0 + 0.5 * z)
    poly = _erfcc_poly(t)
    r = t * jnp.exp(-z * z + poly)
    return jnp.where(x >= 0, r, 2.0 - r)


def erfc_any(x):
    """``erfc`` that is exact to the dtype: XLA's in float64, the fast fit in float32."""
    if x.dtype == jnp.float32:
        return _erfc_fast32(x)
    return erfc(x)


def centred_interval_x2(aq, eps, s):
    """``2 P(|X - q| <= eps)`` for ``X ~ N(0, var)``, from ``aq = |q|`` and ``s = 1 / sqrt(2 var)``.

    ``erfc((aq - eps) s) - erfc((aq + eps) s)``: the second argument is never negative, so only
    the first needs the reflection ``erfc(-z) = 2 - erfc(z)``. In float32 both ``erfcc`` share
    one division: with ``u = 1 + z / 2`` for each argument, ``t_a = u_b / (u_a u_b)`` and
    ``t_b = u_a / (u_a u_b)`` (an overflowing product gives ``t = 0``, the limit). The SM
    sample loop sums this and halves once (:func:`hrdanger.danger.pdi_points_sum`).
    """
    lo = aq - eps
    if lo.dtype != jnp.float32:
        return erfc(lo * s) - erfc((aq + eps) * s)
    z_a = jnp.abs(lo) * s
    z_b = (aq + eps) * s
    u_a = 1.0 + 0.5 * z_a
    u_b = 1.0 + 0.5 * z_b
    r = 1.0 / (u_a * u_b)
    t_a, t_b = u_b * r, u_a * r
    e_a = t_a * jnp.exp(_erfcc_poly(t_a) - z_a * z_a)
    e_b = t_b * jnp.exp(_erfcc_poly(t_b) - z_b * z_b)
    return jnp.where(lo >= 0, e_a, 2.0 - e_a) - e_b


def centred_interval(q, eps, var):
    """``P(|X - q| <= eps)`` for ``X ~ N(0, var)``: the SM danger index of method §5.

    Symmetric in ``q``, so the limits ``(|q| - eps, |q| + eps)`` already have a non-negative
    centre: two ``erfc`` and no branch, the hot path of the SM path danger index
    (:func:`centred_interval_x2`).
    """
    return 0.5 * centred_interval_x2(jnp.abs(q), eps, jax.lax.rsqrt(2.0 * var))
