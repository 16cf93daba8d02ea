"""Maximum-likelihood calibration of the linear stochastic model on real tracks (method §6).

Data: prediction windows (:func:`hrdanger.datasets.preprocess.prediction_windows`) of people
walking at the last observation, and their true positions ``(p_ln, p_lt)`` in the human frame
of the observed pose at horizons ``h`` (0.5 to 4 s by default; every window has every horizon,
so each horizon has the same weight in the likelihood).

Model. The SM of method §2 says ``p_lt | p_ln ~ N(0, sigma_p^2(p_ln))`` with
``sigma_p^2 = dt^4 sigma2_lt (k-1) k (2k-1) / 6 + sigma2_v0 (k dt)^2``, ``k = p_ln / (v_ln dt)``.
Real lateral offsets are heavy-tailed (people who turn, stop or were annotated badly), and a
plain Gaussian likelihood fitted to them has a band four times wider than most people need. So
the likelihood is a **Gaussian with an outlier component** (a robust likelihood, choice):

    f(p_lt | p_ln) = (1 - pi) N(p_lt; 0, s^2) + pi N(p_lt; 0, kappa s^2),  s^2 = sigma_p^2(p_ln),

with ``0 <= pi <= 1`` the outlier share and ``kappa > 1`` the outliers' variance ratio, both fitted.
The calibrated SM is the core Gaussian: the model of the ``1 - pi`` people who walk on, with the
outliers explained by the second component instead of inflating everybody's variance. Why not
the alternatives: a Student-t fit has ``nu`` about 2.4 on ETH, and then its scale gives a 3-sigma
band that covers only 93-95% (the t's tails lie outside it) while its variance (``nu/(nu-2)``
times the scale) doubles the band; a per-horizon weighting alone changes nothing here, since
every horizon already has the same number of points, and it cannot remove the outliers' pull.

Why ``sigma2_v0``. With the paper's certain initial state the variance grows like ``t^3``
(about 0.13 m at 1 s); real people drift sideways from the start because the observed heading
is off by a few degrees, a lateral velocity that is uncertain at ``t = 0``: the variance term
``sigma2_v0 t^2`` (method §2 extension) grows linearly in standard deviation, as the data do.

Longitudinal speed. Lateral data alone identify only ``sigma2_lt / v_ln^3`` and
``sigma2_v0 / v_ln^2``, so ``v_ln`` comes from the longitudinal positions, with the same robust
likelihood: ``p_ln - v_ln h ~ (1 - pi_ln) N(0, (s_ln h)^2) + pi_ln N(0, kappa_ln (s_ln h)^2)``.
The joint likelihood of ``(p_ln, p_lt)`` is the product of the two terms.

Points with ``p_ln <= 0`` (the person turned back) carry no lateral likelihood: the SM is not
defined behind the person (method §2 gives it zero danger there). They are counted and reported,
and count as misses in the coverage. A point within :data:`P_LN_TIE` (a nanometre) of the
person's observed position counts as ``p_ln = 0``: a person standing still has ``p_ln`` of
rounding size, whose sign the processor's floating-point code decides (a fused multiply-add or
not), and one such point moved the fit by a few 1e-6.

The optimiser is optax: Adam on unconstrained parameters (logs and logits), then L-BFGS with a
zoom line search to polish to a stationary point, all jitted; the result reports the gradient
norm reached.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from hrdanger.models import StochasticModel, lateral_mean_var, model_kind
from hrdanger.numerics import LOG_2PI

__all__ = [
    "CalibrationResult",
    "band_coverage",
    "timed_box_coverage",
    "calibrate_sm",
    "calibrate_cv_scale",
    "robust_log_pdf",
]


def robust_log_pdf(x, var, outlier_weight, outlier_ratio):
    """``log[(1 - pi) N(x; 0, var) + pi N(x; 0, kappa var)]``, elementwise.

    Args:
      x: ``(...)`` residuals.
      var: ``(...)`` core variances (> 0).
      outlier_weight: ``pi`` in ``[0, 1]``.
      outlier_ratio: ``kappa`` >= 1.
    """
    core = -0.5 * (x**2 / var + jnp.log(var) + LOG_2PI)
    wide = -0.5 * (x**2 / (outlier_ratio * var) + jnp.log(outlier_ratio * var) + LOG_2PI)
    return jnp.logaddexp(jnp.log1p(-outlier_weight) + core, jnp.log(outlier_weight) + wide)


class CalibrationResult(NamedTuple):
    """Outcome of :func:`calibrate_sm`.

    Attributes:
      model: the calibrated SM (the core Gaussian of the robust likelihood).
      outlier_weight: lateral outlier share ``pi``.
      outlier_ratio: lateral outlier variance ratio ``kappa``.
      s_ln: longitudinal spread of the core [m/s] (``p_ln`` std is ``s_ln h``).
      outlier_weight_ln, outlier_ratio_ln: the longitudinal outlier component.
      nll: mean negative log-likelihood per window and horizon at the optimum (both terms).
      grad_norm: gradient norm of the loss at the optimum (unconstrained parameters).
      n_points: ``(W, Hn)`` points used; ``n_behind``: of which ``p_ln <= P_LN_TIE`` (no lateral
        term).
      history: ``(steps,)`` loss after each optimiser step (Adam, then L-BFGS).
    """

    model: StochasticModel
    outlier_weight: float
    outlier_ratio: float
    s_ln: float
    outlier_weight_ln: float
    outlier_ratio_ln: float
    nll: float
    grad_norm: float
    n_points: int
    n_behind: int
    history: np.ndarray

    def as_dict(self) -> dict:
        """JSON-ready summary (floats only)."""
        return {
            "v_ln": float(self.model.v_ln),
            "sigma2_lt": float(self.model.sigma2_lt),
            "sigma2_v0": float(self.model.sigma2_v0),
            "dt": float(self.model.dt),
            "var_min": float(self.model.var_min),
            "outlier_weight": self.outlier_weight,
            "outlier_ratio": self.outlier_ratio,
            "s_ln": self.s_ln,
            "outlier_weight_ln": self.outlier_weight_ln,
            "outlier_ratio_ln": self.outlier_ratio_ln,
            "nll": self.nll,
            "grad_norm": self.grad_norm,
            "n_points": self.n_points,
            "n_behind": self.n_behind,
        }


def _unpack(theta, dt, var_min):
    model = StochasticModel(
        v_ln=jnp.exp(theta[0]),
        dt=dt,
        sigma2_lt=jnp.exp(theta[1]),
        var_min=var_min,
        sigma2_v0=jnp.exp(theta[2]),
    )
    pi_lt, kappa_lt = jax.nn.sigmoid(theta[3]), 1.0 + jnp.exp(theta[4])
    s_ln, pi_ln, kappa_ln = jnp.exp(theta[5]), jax.nn.sigmoid(theta[6]), 1.0 + jnp.exp(theta[7])
    return model, pi_lt, kappa_lt, s_ln, pi_ln, kappa_ln


#: ``p_ln`` at or below which a point counts as behind (or at) the person (module docstring) [m].
P_LN_TIE = 1e-9


def _loss(theta, p_ln, p_lt, h, dt, var_min):
    model, pi_lt, kappa_lt, s_ln, pi_ln, kappa_ln = _unpack(theta, dt, var_min)
    ahead = p_ln > P_LN_TIE
    lat = robust_log_pdf(p_lt, model.lateral_variance(jnp.where(ahead, p_ln, 1.0)), pi_lt, kappa_lt)
    lon = robust_log_pdf(p_ln - model.v_ln * h, (s_ln * h) ** 2, pi_ln, kappa_ln)
    return -jnp.mean(jnp.where(ahead, lat, 0.0) + lon)


def _optimise(loss, theta0, adam_steps: int, lbfgs_steps: int, learning_rate: float):
    adam = optax.adam(learning_rate)

    def adam_step(carry, _):
        theta, state = carry
        value, grad = jax.value_and_grad(loss)(theta)
        updates, state = adam.update(grad, state, theta)
        return (optax.apply_updates(theta, updates), state), value

    (theta, _), hist_adam = jax.lax.scan(
        adam_step, (theta0, adam.init(theta0)), None, length=adam_steps
    )
    lbfgs = optax.lbfgs()
    value_and_grad = optax.value_and_grad_from_state(loss)

    def lbfgs_step(carry, _):
        theta, state = carry
        value, grad = value_and_grad(theta, state=state)
        updates, state = lbfgs.update(grad, state, theta, value=value, grad=grad, value_fn=loss)
        return (optax.apply_updates(theta, updates), state), value

    (theta, _), hist_lbfgs = jax.lax.scan(
        lbfgs_step, (theta, lbfgs.init(theta)), None, length=lbfgs_steps
    )
    return theta, jnp.concatenate([hist_adam, hist_lbfgs])


def calibrate_sm(
    p_hf,
    horizons,
    *,
    init: StochasticModel | None = None,
    adam_steps: int = 1500,
    lbfgs_steps: int = 100,
    learning_rate: float = 0.05,
) -> CalibrationResult:
    """Fit ``v_ln, sigma2_lt, sigma2_v0`` (and the outlier components) by maximum likelihood.

    Args:
      p_hf: ``(W, Hn, 2)`` true positions ``(p_ln, p_lt)`` in the human frame of each window's
        observed pose, at ``horizons``.
      horizons: ``(Hn,)`` seconds (> 0).
      init: starting SM (default: the paper's); its ``dt`` and ``var_min`` are kept.
      adam_steps, lbfgs_steps, learning_rate: optimiser schedule.

    Returns:
      :class:`CalibrationResult`.
    """
    p_hf = np.asarray(p_hf, dtype=float)
    horizons = np.asarray(horizons, dtype=float)
    if p_hf.ndim != 3 or p_hf.shape[-1] != 2 or p_hf.shape[1] != horizons.shape[0]:
        raise ValueError(
            f"p_hf must have shape (W, {horizons.shape[0]}, 2) to match horizons, got {p_hf.shape}"
        )
    if p_hf.shape[0] < 10:
        raise ValueError(f"p_hf has {p_hf.shape[0]} windows; calibration needs at least 10")
    if not np.all(np.isfinite(p_hf)):
        raise ValueError("p_hf must be finite")
    if np.any(horizons <= 0):
        raise ValueError(f"horizons must be > 0, got {horizons.tolist()}")
    init = StochasticModel() if init is None else init
    dt, var_min = float(init.dt), float(init.var_min)
    p_ln = jnp.asarray(p_hf[..., 0])
    p_lt = jnp.asarray(p_hf[..., 1])
    h = jnp.asarray(np.broadcast_to(horizons, p_hf.shape[:2]))

    def loss(theta):
        return _loss(theta, p_ln, p_lt, h, dt, var_min)

    # Start from the paper's SM, a small initial-velocity variance, 5% outliers with a 100x
    # variance, and the data's median speed.
    v0 = float(np.median(p_hf[..., 0] / horizons))
    theta0 = jnp.asarray(
        [
            np.log(v0 if v0 > 0.1 else float(init.v_ln)),
            np.log(float(init.sigma2_lt)),
            np.log(max(float(init.sigma2_v0), 1e-2)),
            np.log(0.05 / 0.95),
            np.log(99.0),
            np.log(0.3),
            np.log(0.05 / 0.95),
            np.log(99.0),
        ]
    )
    theta, hist = jax.jit(_optimise, static_argnums=(0, 2, 3))(
        loss, theta0, int(adam_steps), int(lbfgs_steps), float(learning_rate)
    )
    grad_norm = float(jnp.linalg.norm(jax.grad(loss)(theta)))
    model, pi_lt, kappa_lt, s_ln, pi_ln, kappa_ln = _unpack(theta, dt, var_min)
    model = StochasticModel(
        v_ln=float(model.v_ln),
        dt=dt,
        sigma2_lt=float(model.sigma2_lt),
        var_min=var_min,
        sigma2_v0=float(model.sigma2_v0),
    )
    return CalibrationResult(
        model=model,
        outlier_weight=float(pi_lt),
        outlier_ratio=float(kappa_lt),
        s_ln=float(s_ln),
        outlier_weight_ln=float(pi_ln),
        outlier_ratio_ln=float(kappa_ln),
        nll=float(loss(theta)),
        grad_norm=grad_norm,
        n_points=int(p_ln.size),
        n_behind=int(np.sum(p_hf[..., 0] <= P_LN_TIE)),
        history=np.asarray(hist),
    )


def calibrate_cv_scale(lateral_error, horizons, *, steps: int = 1500) -> tuple[float, float, float]:
    """Robust ML of the constant-velocity anchor's lateral spread ``sigma(h) = c h``.

    Args:
      lateral_error: ``(W, Hn)`` lateral offsets of the truth from the CV prediction [m].
      horizons: ``(Hn,)`` seconds.

    Returns:
      ``(c, outlier_weight, outlier_ratio)`` of the Gaussian-with-outlier likelihood.
    """
    e = jnp.asarray(np.asarray(lateral_error, float))
    h = jnp.asarray(np.broadcast_to(np.asarray(horizons, float), e.shape))

    def loss(theta):
        var = (jnp.exp(theta[0]) * h) ** 2
        return -jnp.mean(robust_log_pdf(e, var, jax.nn.sigmoid(theta[1]), 1.0 + jnp.exp(theta[2])))

    theta0 = jnp.asarray([np.log(0.2), np.log(0.05 / 0.95), np.log(99.0)])
    theta, _ = jax.jit(_optimise, static_argnums=(0, 2, 3))(loss, theta0, steps, 50, 0.05)
    return (
        float(jnp.exp(theta[0])),
        float(jax.nn.sigmoid(theta[1])),
        float(1.0 + jnp.exp(theta[2])),
    )


def band_coverage(model, p_hf, n_sigma: float = 3.0, variance: str = "total"):
    """Coverage and width of the ``n_sigma`` lateral band at the true longitudinal position.

    A true position ``(p_ln, p_lt)`` is covered when ``|p_lt - m(p_ln)| <= n_sigma s(p_ln)``,
    with ``m, s^2`` the model's lateral mean and variance at ``p_ln`` (SM: ``0`` and
    ``lateral_variance``; GMR models: their summary path, ``variance`` ``"total"`` or
    ``"calinon"``). Points behind the person (``p_ln <= 0``) count as misses for the SM.

    Args:
      model: ``StochasticModel``, ``GMR``, ``MixtureGMR`` or ``GMM`` (its exact conditional).
      p_hf: ``(W, Hn, 2)`` true human-frame positions.

    Returns:
      ``coverage (Hn,)`` fractions and ``half_width (Hn,)`` medians of ``n_sigma s`` [m].
    """
    inside, half = _band(model, jnp.asarray(p_hf), float(n_sigma), variance)
    coverage = np.mean(np.asarray(inside), axis=0, dtype=float)
    return coverage, np.median(np.asarray(half, dtype=float), axis=0)


@functools.partial(jax.jit, static_argnames=("n_sigma", "variance"))
def _band(model, p, n_sigma: float, variance: str):
    # One compiled function: evaluated op by op, a GMR's conditional compiles every primitive.
    mean, var = lateral_mean_var(model, p[..., 0], variance)
    inside = jnp.abs(p[..., 1] - mean) <= n_sigma * jnp.sqrt(var)
    if model_kind(model) == "sm":  # the SM is not defined behind the person
        inside = inside & (p[..., 0] > 0)
    return inside, n_sigma * jnp.sqrt(var)


def timed_box_coverage(model, p_hf, horizons, n_sigma: float = 3.0):
    """Coverage and size of the timed SM's ``n_sigma`` box at each horizon (method §5b).

    A true position ``(p_ln, p_lt)`` at horizon ``h`` is covered when ``|p_ln - v_ln h| <=
    n_sigma sigma_ln(h)`` and ``|p_lt| <= n_sigma sigma_lt(h)``, with the variances of
    :meth:`~hrdanger.models.TimedStochasticModel.longitudinal_mean_var` and
    :meth:`~hrdanger.models.TimedStochasticModel.lateral_variance_at`: the 2-D counterpart of
    :func:`band_coverage`, at the horizon's time instead of the true ``p_ln``.

    Args:
      model: a :class:`~hrdanger.models.TimedStochasticModel`.
      p_hf: ``(W, Hn, 2)`` true human-frame positions; ``horizons``: ``(Hn,)`` seconds.

    Returns:
      ``coverage (Hn,)`` fractions, ``half_ln (Hn,)`` and ``half_lt (Hn,)`` half-sizes [m].
    """
    p = np.asarray(p_hf, dtype=float)
    h = np.asarray(horizons, dtype=float)
    if p.ndim != 3 or p.shape[-1] != 2 or p.shape[1] != h.shape[0]:
        raise ValueError(f"p_hf must have shape (W, {h.shape[0]}, 2), got {p.shape}")
    mean, var_ln = (np.asarray(x, dtype=float) for x in model.longitudinal_mean_var(h))
    half_ln = n_sigma * np.sqrt(var_ln)
    half_lt = n_sigma * np.sqrt(np.asarray(model.lateral_variance_at(h), dtype=float))
    inside = (np.abs(p[..., 0] - mean) <= half_ln) & (np.abs(p[..., 1]) <= half_lt)
    return inside.mean(axis=0), half_ln, half_lt
