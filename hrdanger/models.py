"""Human-motion models of the paper as JAX pytrees: SM (method §2), GMM (§3), GMR (§4).

Every field is an array leaf, so models pass through ``jit``/``vmap``/``grad`` and can be
calibrated by gradient descent. Constructors check concrete values (method §11); under a
transform the values are tracers and are not inspected.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import solve_triangular
from jax.scipy.special import logsumexp

from hrdanger.numerics import LOG_2PI, inv_det_2x2, safe_log
from hrdanger.validation import check_finite, check_positive, is_concrete


def _leaf_ok(x) -> bool:
    """True for values a constructor should validate (not tracers, not pytree placeholders)."""
    return isinstance(x, (int, float, np.ndarray, np.generic, jax.Array)) and is_concrete(x)


# ---------------------------------------------------------------------------------------------
# Linear stochastic model (method §2)
# ---------------------------------------------------------------------------------------------
@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class StochasticModel:
    """Linear stochastic model: constant longitudinal speed, random-walk lateral velocity.

    ``x_lt(k+1) = A x_lt(k) + G w(k)``, ``A = [[1, dt], [0, 1]]``, ``G = [0, dt]^T``,
    ``w ~ N(0, sigma2_lt)`` (paper eq. linear_model with the erratum of method §2), and
    ``Sigma_lt(0) = diag(0, sigma2_v0)``.

    Attributes:
      v_ln: longitudinal walking speed [m/s] (paper: 1.2).
      dt: model time step [s] (paper: 0.1).
      sigma2_lt: variance of the lateral acceleration noise ``w`` (paper: 0.5).
      var_min: floor of the lateral position variance [m^2] (method §2 choice).
      sigma2_v0: initial lateral-velocity variance [m^2/s^2] (extension; 0 is the paper).
    """

    v_ln: jax.Array | float = 1.2
    dt: jax.Array | float = 0.1
    sigma2_lt: jax.Array | float = 0.5
    var_min: jax.Array | float = 1e-6
    sigma2_v0: jax.Array | float = 0.0

    def __post_init__(self):
        for name in ("v_ln", "dt", "sigma2_lt", "var_min"):
            v = getattr(self, name)
            if _leaf_ok(v):
                check_positive(name, v)
        if _leaf_ok(self.sigma2_v0):
            check_positive("sigma2_v0", self.sigma2_v0, allow_zero=True)

    def steps(self, p_ln):
        """Real-valued step index ``k(p_ln) = p_ln / (v_ln dt)``."""
        return p_ln / (self.v_ln * self.dt)

    def position_variance_steps(self, k):
        """Closed form ``sigma_p^2(k) = dt^4 sigma2_lt (k-1) k (2k-1) / 6 + sigma2_v0 (k dt)^2``.

        Unfloored; equals the covariance recursion at every integer ``k >= 0``.
        """
        dt = self.dt
        return (
            dt**4 * self.sigma2_lt * (k - 1.0) * k * (2.0 * k - 1.0) / 6.0
            + self.sigma2_v0 * (k * dt) ** 2
        )

    def lateral_variance(self, p_ln):
        """Lateral position variance at longitudinal position ``p_ln`` (method §2).

        Args:
          p_ln: ``(...)`` longitudinal positions in the human frame [m].

        Returns:
          ``(...)`` ``max(sigma_p^2(k(p_ln)), var_min)``.
        """
        p_ln = jnp.asarray(p_ln)
        var = self.position_variance_steps(self.steps(p_ln))
        return jnp.maximum(var, self.var_min)

    def lateral_pdf(self, p_lt, p_ln):
        """``f_SM(p_lt | p_ln) = N(p_lt; 0, sigma_p^2(p_ln))`` (paper eq. pdf_lat_gauss)."""
        var = self.lateral_variance(p_ln)
        return jnp.exp(-0.5 * p_lt**2 / var) / jnp.sqrt(2.0 * jnp.pi * var)

    def log_pdf(self, p_lt, p_ln):
        """``log f_SM(p_lt | p_ln)``, the same API as :meth:`GMR.log_pdf` (no underflow in the
        tails)."""
        var = self.lateral_variance(p_ln)
        return -0.5 * (jnp.asarray(p_lt) ** 2 / var + jnp.log(2.0 * jnp.pi * var))

    def mean_var(self, p_ln):
        """Mean (0) and variance of the lateral position at ``p_ln``; same API as :class:`GMR`."""
        var = self.lateral_variance(p_ln)
        return jnp.zeros_like(var), var


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TimedStochasticModel:
    """The SM in time (extension of method §2): where the person is ``tau`` seconds after the
    observation, not only how far from their path.

    ``p_ln ~ N(v_ln tau, (sigma_v tau)^2)`` (a walking speed with spread ``sigma_v``) and
    ``p_lt ~ N(0, sigma_p^2(tau / dt))`` (the SM's lateral variance at step ``k = tau / dt``),
    independent; both variances floored at the SM's ``var_min``. Its danger index at a
    space-time point ``(q, tau)`` is the probability that the person is within ``eps`` of ``q``
    at ``tau``: a product of two interval masses (method §5).

    Attributes:
      sm: the :class:`StochasticModel` (``v_ln``, the lateral parameters, ``dt``, ``var_min``).
      sigma_v: standard deviation of the walking speed [m/s] (>= 0), calibrated as the core
        spread of the longitudinal positions (:mod:`hrdanger.calibrate`).
    """

    sm: StochasticModel
    sigma_v: jax.Array | float = 0.0

    def __post_init__(self):
        if not isinstance(self.sm, StochasticModel):
            raise TypeError(f"sm must be a StochasticModel, got {type(self.sm).__name__}")
        if _leaf_ok(self.sigma_v):
            check_positive("sigma_v", self.sigma_v, allow_zero=True)

    @property
    def v_ln(self):
        return self.sm.v_ln

    def longitudinal_mean_var(self, tau):
        """Mean ``v_ln tau`` and variance ``max((sigma_v tau)^2, var_min)`` of ``p_ln`` at
        ``tau (...)`` seconds."""
        tau = jnp.asarray(tau)
        return self.sm.v_ln * tau, jnp.maximum((self.sigma_v * tau) ** 2, self.sm.var_min)

    def lateral_variance_at(self, tau):
        """``max(sigma_p^2(tau / dt), var_min)``: the lateral variance at ``tau (...)`` seconds."""
        k = jnp.asarray(tau) / self.sm.dt
        return jnp.maximum(self.sm.position_variance_steps(k), self.sm.var_min)

    def log_pdf_at(self, p, tau):
        """``log f(p | tau)`` of human-frame positions ``p (..., 2)`` at ``tau (...)`` seconds."""
        p = jnp.asarray(p)
        m, v_ln = self.longitudinal_mean_var(tau)
        v_lt = self.lateral_variance_at(tau)
        return (
            -0.5 * ((p[..., 0] - m) ** 2 / v_ln + (p[..., 1]) ** 2 / v_lt + jnp.log(v_ln * v_lt))
            - LOG_2PI
        )


def covariance_recursion(model: StochasticModel, n_steps: int) -> np.ndarray:
    """``Sigma(k+1) = A Sigma(k) A^T + Sigma_w`` for ``k = 0..n_steps`` (NumPy, float64).

    Returns ``(n_steps + 1, 2, 2)`` covariances of ``[p_lt, v_lt]``; the reference that the
    closed form of :meth:`StochasticModel.position_variance_steps` is tested against.
    """
    dt = float(model.dt)
    A = np.array([[1.0, dt], [0.0, 1.0]])
    Sw = np.diag([0.0, dt**2 * float(model.sigma2_lt)])
    out = np.zeros((n_steps + 1, 2, 2))
    out[0] = np.diag([0.0, float(model.sigma2_v0)])
    for k in range(n_steps):
        out[k + 1] = A @ out[k] @ A.T + Sw
    return out


# ---------------------------------------------------------------------------------------------
# Gaussian mixture model (method §3)
# ---------------------------------------------------------------------------------------------
#: The GMM's danger indices (:attr:`GMM.pdi`); the first is the default.
GMM_PDI = ("conditional", "box", "line")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GMM:
    """Gaussian mixture ``f_GMM(xi) = sum_k gamma_k N(xi; mu_k, Sigma_k)`` (method §3).

    The paper's mixtures are bivariate, over human-frame positions ``(p_ln, p_lt)``: the danger
    functions, regions and GMR take those only. :func:`hrdanger.fit_gmm` fits any dimension
    ``d``, and the densities below work in any ``d``.

    Attributes:
      weights: ``(K,)`` priors ``gamma_k`` (non-negative, summing to 1; zeros allowed).
      means: ``(K, d)`` component means (``(mu_ln, mu_lt)`` in 2-D).
      covs: ``(K, d, d)`` symmetric positive-definite covariances.
      pdi: which danger index of method §5 the mixture gives (static; one of :data:`GMM_PDI`):
        ``"conditional"`` (default): ``DI(q)`` the probability that the person is within
        ``eps`` of ``q_lt`` laterally given that they are within ``eps`` of ``q_ln``
        longitudinally, box mass over band mass, and ``PDI`` its sum over the sample points,
        the scale of the SM and GMR indices; ``"box"``: ``DI(q)`` the box mass of eq. DI_GMM,
        summed over the same points; ``"line"``: the paper's ``PDI_GMM``, the line integral of
        the density (``DI`` the box mass).
    """

    weights: jax.Array
    means: jax.Array
    covs: jax.Array
    pdi: str = dataclasses.field(default="conditional", metadata=dict(static=True))

    def __post_init__(self):
        if self.pdi not in GMM_PDI:
            raise ValueError(f"GMM pdi must be one of {', '.join(GMM_PDI)}; got {self.pdi!r}")
        w, m, c = self.weights, self.means, self.covs
        if not all(_leaf_ok(x) for x in (w, m, c)):
            return
        w, m, c = np.asarray(w), np.asarray(m), np.asarray(c)
        d = m.shape[-1] if m.ndim else 0
        if w.ndim < 1 or m.ndim < 2 or d < 1 or c.shape[-2:] != (d, d):
            raise ValueError(
                "GMM needs weights (K,), means (K, d), covs (K, d, d); got shapes "
                f"{w.shape}, {m.shape}, {c.shape}"
            )
        if m.shape[:-1] != w.shape or c.shape[:-2] != w.shape:
            raise ValueError(
                f"GMM shapes disagree: weights {w.shape}, means {m.shape}, covs {c.shape}"
            )
        check_finite("means", m)
        check_finite("covs", c)
        check_positive("weights", w, allow_zero=True)
        if d == 2:
            det = c[..., 0, 0] * c[..., 1, 1] - c[..., 0, 1] * c[..., 1, 0]
            bad = (c[..., 0, 0] <= 0) | (det <= 0)
        else:
            bad = np.linalg.eigvalsh(c).min(axis=-1) <= 0
        if bad.any():
            k = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"covs{list(k)} must be positive definite, got {c[k].tolist()}")

    @property
    def n_components(self) -> int:
        return self.weights.shape[-1]

    @property
    def dim(self) -> int:
        """The dimension ``d`` of the mixture's space (2 for the paper's models)."""
        return self.means.shape[-1]

    def component_log_pdf(self, xi):
        """``(..., K)`` ``log N(xi; mu_k, Sigma_k)`` for ``xi`` of shape ``(..., d)``: closed-form
        2x2 algebra in 2-D (the danger functions' hot path), Cholesky factors otherwise."""
        xi = jnp.asarray(xi)
        diff = xi[..., None, :] - self.means
        covs = jnp.asarray(self.covs)
        if self.dim == 2:
            inv, det = inv_det_2x2(covs)
            maha = jnp.einsum("...ki,kij,...kj->...k", diff, inv, diff)
            return -0.5 * (maha + jnp.log(det)) - LOG_2PI
        low = jnp.linalg.cholesky(covs)
        eye = jnp.broadcast_to(jnp.eye(self.dim, dtype=low.dtype), low.shape)
        inv_low = solve_triangular(low, eye, lower=True)  # L^-1
        y = jnp.einsum("kij,...kj->...ki", inv_low, diff)
        log_det = 2.0 * jnp.sum(jnp.log(jnp.diagonal(low, axis1=-2, axis2=-1)), axis=-1)
        return -0.5 * (jnp.sum(y * y, axis=-1) + log_det + self.dim * LOG_2PI)

    def log_pdf(self, xi):
        """``(...)`` ``log f_GMM(xi)`` for ``xi (..., d)``, by log-sum-exp."""
        return logsumexp(self.component_log_pdf(xi) + safe_log(self.weights), axis=-1)

    def pdf(self, xi):
        """``(...)`` ``f_GMM(xi)`` for ``xi (..., d)``."""
        return jnp.exp(self.log_pdf(xi))


def combine_gmms(gmms: Sequence[GMM], counts) -> GMM:
    """All class components in one GMM (paper eq. GMM_all_three, method §3).

    ``gamma_i = eta(i) n_c(i) / n``: each component keeps its in-class prior ``eta`` scaled by
    the share of paths of its class.

    Args:
      gmms: class GMMs (e.g. straight, rightward, leftward).
      counts: ``(C,)`` number of paths of each class.
    """
    counts = jnp.asarray(counts)
    if len(gmms) != counts.shape[0]:
        raise ValueError(f"counts must have one entry per GMM ({len(gmms)}), got {counts.shape}")
    if is_concrete(counts):
        check_positive("counts", counts)
    share = counts / jnp.sum(counts)
    return GMM(
        weights=jnp.concatenate([g.weights * share[i] for i, g in enumerate(gmms)]),
        means=jnp.concatenate([g.means for g in gmms]),
        covs=jnp.concatenate([g.covs for g in gmms]),
    )


# ---------------------------------------------------------------------------------------------
# Gaussian mixture regression (method §4)
# ---------------------------------------------------------------------------------------------
def _conditionals(gmms, class_weights, p_ln):
    """The conditional mixtures of the GMRs of ``gmms`` at ``p_ln (...)``, weighted by
    ``class_weights (C,)`` (``None`` for one GMR) and flattened: ``beta (..., sum K_c)``,
    ``mean (..., sum K_c)``, ``var (sum K_c,)``, each class's ``beta`` the softmax of its log
    weights ``log(gamma_k N(p_ln; mu_ln,k, s_ln,k^2))``.

    Every component's terms come from one array over all the classes (only the softmax is per
    class, on static slices), and the softmax takes one ``exp`` a component (``logsumexp`` and
    then ``exp(log_w - lse)`` take two). In the engine's kernels, which evaluate a conditional
    at every sample of every edge, this cut the compile time of the three-class GMR's kernels by
    11-23 % against one conditional a class, at the same run time (docs/engine.md)."""
    means = jnp.concatenate([g.means for g in gmms])
    covs = jnp.concatenate([g.covs for g in gmms])
    log_pi = jnp.concatenate([safe_log(g.weights) for g in gmms])
    p_ln = jnp.asarray(p_ln)
    mu_ln, mu_lt = means[:, 0], means[:, 1]
    s_ln2, s_lnlt, s_lt2 = covs[:, 0, 0], covs[:, 0, 1], covs[:, 1, 1]
    d = p_ln[..., None] - mu_ln
    log_w = log_pi - 0.5 * (d**2 / s_ln2 + jnp.log(2.0 * jnp.pi * s_ln2))
    parts, lo = [], 0
    for i, g in enumerate(gmms):
        hi = lo + g.weights.shape[0]
        part = jax.nn.softmax(log_w[..., lo:hi], axis=-1)
        parts.append(part if class_weights is None else class_weights[i] * part)
        lo = hi
    beta = jnp.concatenate(parts, axis=-1)
    mean = mu_lt + s_lnlt / s_ln2 * d
    var = s_lt2 - s_lnlt**2 / s_ln2
    return beta, mean, var


def _summary_path(model, p_ln, kind: str):
    """GMR summary mean and variance (Calinon's or the law of total variance), method §4."""
    if kind not in ("calinon", "total"):
        raise ValueError(f"kind must be 'calinon' or 'total', got {kind!r}")
    beta, mean_k, var_k = model.conditional(p_ln)
    mean = jnp.sum(beta * mean_k, axis=-1)
    if kind == "calinon":
        return mean, jnp.sum(beta**2 * var_k, axis=-1)
    total = jnp.sum(beta * (var_k + mean_k**2), axis=-1) - mean**2
    return mean, jnp.maximum(total, 0.0)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GMR:
    """Gaussian mixture regression of ``p_lt`` on ``p_ln`` from a bivariate GMM (method §4).

    ``f_GMR(p_lt | p_ln) = sum_k beta_k(p_ln) N(p_lt; phat_lt,k(p_ln), shat_lt,k^2)`` with
    ``phat = mu_lt + s_lnlt / s_ln^2 (p_ln - mu_ln)``, ``shat^2 = s_lt^2 - s_lnlt^2 / s_ln^2``
    and ``beta_k`` the posterior of component ``k`` given ``p_ln`` (log domain) — paper
    eq. pdf_GMR with the errata of method §4.
    """

    gmm: GMM

    def conditional(self, p_ln):
        """Conditional mixture at ``p_ln (...)``.

        Returns:
          ``beta (..., K)``, ``mean (..., K)``, ``var (K,)``.
        """
        return _conditionals((self.gmm,), None, p_ln)

    def log_pdf(self, p_lt, p_ln):
        """``(...)`` ``log f_GMR(p_lt | p_ln)`` in the log domain (no underflow in the tails)."""
        return _conditional_log_pdf(self, p_lt, p_ln)

    def pdf(self, p_lt, p_ln):
        """``(...)`` ``f_GMR(p_lt | p_ln)``; ``p_lt`` and ``p_ln`` broadcast."""
        beta, mean, var = self.conditional(p_ln)
        p_lt = jnp.asarray(p_lt)[..., None]
        return jnp.sum(
            beta * jnp.exp(-0.5 * (p_lt - mean) ** 2 / var) / jnp.sqrt(2 * jnp.pi * var), -1
        )

    def mean_var(self, p_ln, kind: str = "calinon"):
        """Summary path: mean ``sum_k beta_k phat_k`` and a variance (method §4).

        ``kind="calinon"``: ``sum_k beta_k^2 shat_k^2`` (the paper's, Calinon 2007);
        ``kind="total"``: the law of total variance of the conditional mixture.
        """
        return _summary_path(self, p_ln, kind)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class MixtureGMR:
    """Class-weighted mixture of GMRs: ``f(p_lt | p_ln) = sum_c w_c f_GMR,c(p_lt | p_ln)``.

    The reading of paper eq. pdf_GMR_all_three chosen in method §4, with ``w_c = n_c / n``.

    Attributes:
      gmrs: tuple of class :class:`GMR` models.
      class_weights: ``(C,)`` non-negative weights summing to 1.
    """

    gmrs: tuple
    class_weights: jax.Array

    def conditional(self, p_ln):
        """Flattened conditional mixture: ``beta (..., sum K_c)``, ``mean``, ``var``."""
        return _conditionals(tuple(g.gmm for g in self.gmrs), self.class_weights, p_ln)

    def pdf(self, p_lt, p_ln):
        """``(...)`` ``sum_c w_c f_GMR,c(p_lt | p_ln)``."""
        return sum(w * g.pdf(p_lt, p_ln) for w, g in zip(self.class_weights, self.gmrs))

    def log_pdf(self, p_lt, p_ln):
        """``(...)`` log of :meth:`pdf`, in the log domain."""
        return _conditional_log_pdf(self, p_lt, p_ln)

    def mean_var(self, p_ln, kind: str = "calinon"):
        """As :meth:`GMR.mean_var` over the flattened class-weighted mixture."""
        return _summary_path(self, p_ln, kind)


def _conditional_log_pdf(model, p_lt, p_ln):
    beta, mean, var = model.conditional(p_ln)
    p_lt = jnp.asarray(p_lt)[..., None]
    comp = -0.5 * ((p_lt - mean) ** 2 / var + jnp.log(2.0 * jnp.pi * var))
    return logsumexp(comp + safe_log(beta), axis=-1)


def combine_gmrs(gmrs: Sequence[GMR], counts) -> MixtureGMR:
    """Class-weighted GMR combination of method §4 with weights ``n_c / n``."""
    counts = jnp.asarray(counts)
    if len(gmrs) != counts.shape[0]:
        raise ValueError(f"counts must have one entry per GMR ({len(gmrs)}), got {counts.shape}")
    if is_concrete(counts):
        check_positive("counts", counts)
    return MixtureGMR(gmrs=tuple(gmrs), class_weights=counts / jnp.sum(counts))


# ---------------------------------------------------------------------------------------------
# The one dispatch on the model kind
# ---------------------------------------------------------------------------------------------
Model = StochasticModel | GMR | MixtureGMR | GMM

_KINDS = ((StochasticModel, "sm"), ((GMR, MixtureGMR), "gmr"), (GMM, "gmm"))


def _mixtures(model):
    if isinstance(model, GMM):
        return [model]
    if isinstance(model, GMR):
        return [model.gmm]
    return [g.gmm for g in model.gmrs]


def model_kind(model) -> str:
    """Which formulas of method §5 apply to ``model``: the only place that maps model types to them.

    Returns:
      ``"sm"`` for a :class:`StochasticModel` (a Gaussian lateral density), ``"gmr"`` for a
      :class:`GMR` or :class:`MixtureGMR` (a lateral mixture conditional on ``p_ln``), ``"gmm"``
      for a :class:`GMM` (a bivariate density).

    Raises:
      TypeError: ``model`` is none of these.
      ValueError: a mixture that is not over the human frame (``means`` not ``(K, 2)``).
    """
    for types, kind in _KINDS:
        if isinstance(model, types):
            if kind != "sm":
                for g in _mixtures(model):
                    shape = np.shape(g.means)
                    if len(shape) < 1 or shape[-1] != 2:
                        raise ValueError(
                            "the danger formulas of method §5 need a mixture over human-frame "
                            f"positions (means of shape (K, 2)), got means of shape {shape}"
                        )
            return kind
    raise TypeError(
        f"model must be a StochasticModel, GMR, MixtureGMR or GMM, got {type(model).__name__}"
    )


def is_line_gmm(model) -> bool:
    """True for a :class:`GMM` whose PDI is the paper's line integral (``pdi="line"``, eq.
    PDI_GMM): a density per metre, with its own kernel. Every other model (the timed SM
    included) sums its DI over the sample points. The one place that tells the two apart."""
    return isinstance(model, GMM) and model.pdi == "line"


def as_gmr(model):
    """A mixture model as a lateral density conditional on ``p_ln``: a ``"gmr"`` model as it is,
    a :class:`GMM` as the :class:`GMR` of itself (its exact conditional ``f_GMM(p_lt | p_ln)``)."""
    return GMR(model) if model_kind(model) == "gmm" else model


def lateral_mean_var(model, p_ln, variance: str = "total"):
    """Mean and variance of the lateral position at ``p_ln (...)``, for any model.

    SM: mean 0 and :meth:`StochasticModel.lateral_variance`; GMR, MixtureGMR and GMM (through
    :func:`as_gmr`): the summary path of :meth:`GMR.mean_var` with the ``variance`` ``"total"``
    (law of total variance) or ``"calinon"`` (method §4).
    """
    if model_kind(model) == "sm":
        return model.mean_var(p_ln)
    return as_gmr(model).mean_var(p_ln, kind=variance)
