"""Expectation-maximisation for Gaussian mixtures in any dimension (method §3), jit-compiled
end to end.

The paper fits bivariate mixtures of human-frame positions; users fit their own features, so
``fit_gmm`` takes ``(n, d)`` data for any ``d``. The E-step works in the log domain (log-sum-exp
responsibilities) with each covariance's Cholesky factor written out per entry (``d (d + 1) / 2``
scalars); the M-step follows scikit-learn's ``GaussianMixture`` exactly (``nk + 10 eps``,
covariances centred per component plus ``reg_covar`` on the diagonal), so from the same
initialisation both reach the same log-likelihood after the same number of iterations.

Layout: the points as ``d`` coordinate columns of length ``n`` and one row of length ``n`` per
component, in static loops over the components and the coordinates: every operation is
elementwise over the points and every reduction runs along them (an ``(n, K)`` layout, with
its reductions over the short component axis, ran 1.3-2x slower; 2x2 closed forms were 3-9x
faster than Cholesky solves through LAPACK on this CPU, which the per-entry factor keeps).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hrdanger.models import GMM
from hrdanger.numerics import LOG_2PI, safe_log
from hrdanger.validation import check_finite, check_positive, is_concrete


class GMMInit(NamedTuple):
    """Explicit EM starting point: ``weights (K,)``, ``means (K, d)``, ``covs (K, d, d)``."""

    weights: jax.Array
    means: jax.Array
    covs: jax.Array


class FitResult(NamedTuple):
    """Outcome of :func:`fit_gmm`.

    Attributes:
      gmm: the fitted mixture.
      log_likelihood: mean log-likelihood per sample of the fitted ``gmm``.
      n_iter: EM iterations run.
      converged: whether the change of the mean log-likelihood fell below ``tol``.
      history: ``(max_iter,)`` mean log-likelihood at the E-step of each iteration (of the
        parameters before that iteration's M-step, as scikit-learn's ``lower_bound_``); entries
        past ``n_iter`` repeat the last one.
    """

    gmm: GMM
    log_likelihood: jax.Array
    n_iter: jax.Array
    converged: jax.Array
    history: jax.Array

    def bic(self, xi) -> jax.Array:
        """Bayesian information criterion ``-2 n LL + p log n`` with the free parameters of full
        covariances, ``p = K d + K d (d + 1) / 2 + K - 1`` (``6 K - 1`` in 2-D)."""
        n = jnp.asarray(xi).shape[0]
        k, d = self.gmm.n_components, self.gmm.dim
        p = k * d + k * d * (d + 1) // 2 + k - 1
        return -2.0 * n * self.log_likelihood + p * jnp.log(n)


def cholesky_entries(cov):
    """Lower Cholesky factor of one ``(d, d)`` covariance as nested lists ``L[i][j]``, ``j <= i``
    (scalars): written out per entry, so that XLA fuses it with its users."""
    d = cov.shape[-1]
    low = [[None] * d for _ in range(d)]
    for i in range(d):
        for j in range(i + 1):
            s = cov[i, j]
            for m in range(j):
                s = s - low[i][m] * low[j][m]
            low[i][j] = jnp.sqrt(s) if i == j else s / low[j][j]
    return low


def _component_rows(gmm: GMM, cols):
    """``K`` arrays ``(n,)``: ``log w_k + log N(x; mu_k, Sigma_k)`` from ``d`` coordinate
    columns ``cols``, the Mahalanobis term by forward substitution with the per-entry Cholesky
    factor ``L``: ``y = L^-1 (x - mu)``, ``log |Sigma| = 2 sum log L_ii``."""
    d = len(cols)
    rows = []
    for k in range(gmm.means.shape[0]):
        low = cholesky_entries(gmm.covs[k])
        maha, ys = 0.0, []
        for i in range(d):
            r = cols[i] - gmm.means[k, i]
            for j in range(i):
                r = r - low[i][j] * ys[j]
            y = r * (1.0 / low[i][i])
            ys.append(y)
            maha = maha + y * y
        log_det = 2.0 * sum(jnp.log(low[i][i]) for i in range(d))
        log_w = safe_log(gmm.weights[k])
        rows.append(-0.5 * (maha + log_det + d * LOG_2PI) + log_w)
    return rows


def _log_sum_exp(rows):
    """``log sum_k exp(rows_k)`` elementwise over a list of arrays (stable)."""
    top = rows[0]
    for r in rows[1:]:
        top = jnp.maximum(top, r)
    top = jnp.where(jnp.isfinite(top), top, 0.0)
    total = jnp.exp(rows[0] - top)
    for r in rows[1:]:
        total = total + jnp.exp(r - top)
    return top + jnp.log(total)


def _columns(xi):
    return [xi[:, i] for i in range(xi.shape[1])]


def e_step(gmm: GMM, xi):
    """Mean log-likelihood and ``(n, K)`` log-responsibilities of ``xi (n, d)``."""
    rows = _component_rows(gmm, _columns(xi))
    lse = _log_sum_exp(rows)
    return jnp.mean(lse), jnp.stack([r - lse for r in rows], axis=-1)


def _moments(resp_rows, cols, reg_covar, eps):
    """The M-step from per-component responsibility rows ``(n,)``: weights, means and
    covariances centred per component (no raw-moment cancellation far from the origin)."""
    d = len(cols)
    nks, means, covs = [], [], []
    for resp in resp_rows:
        nk = jnp.sum(resp) + 10.0 * eps
        m = [jnp.dot(resp, x) / nk for x in cols]
        dev = [x - mi for x, mi in zip(cols, m)]
        c = [[None] * d for _ in range(d)]
        for i in range(d):
            rd = resp * dev[i]
            for j in range(i + 1):
                c[i][j] = c[j][i] = jnp.sum(rd * dev[j]) / nk + (reg_covar if i == j else 0.0)
        nks.append(nk)
        means.append(jnp.stack(m))
        covs.append(jnp.stack([jnp.stack(row) for row in c]))
    nk = jnp.stack(nks)
    return GMM(weights=nk / jnp.sum(nk), means=jnp.stack(means), covs=jnp.stack(covs))


def _em_step(gmm: GMM, cols, reg_covar):
    """One EM iteration in the per-component layout: the mean log-likelihood of ``gmm`` (its
    E-step) and the M-step's mixture, the same formulas as :func:`e_step` and
    :func:`m_step`."""
    rows = _component_rows(gmm, cols)
    lse = _log_sum_exp(rows)
    eps = jnp.finfo(cols[0].dtype).eps
    return jnp.mean(lse), _moments([jnp.exp(r - lse) for r in rows], cols, reg_covar, eps)


def m_step(xi, resp, reg_covar) -> GMM:
    """Weights, means and centred covariances from ``(n, K)`` responsibilities."""
    eps = jnp.finfo(resp.dtype).eps
    rows = [resp[:, k] for k in range(resp.shape[1])]
    return _moments(rows, _columns(xi), reg_covar, eps)


def _kmeans(xi, k: int, key, n_iter: int = 100):
    """k-means++ seeding then Lloyd iterations; returns ``(n,)`` labels."""
    n = xi.shape[0]
    k0, key = jax.random.split(key)
    first = jax.random.randint(k0, (), 0, n)
    centres = jnp.zeros((k, xi.shape[1]), xi.dtype).at[0].set(xi[first])
    d2 = jnp.sum((xi - xi[first]) ** 2, -1)

    def seed(i, carry):
        centres, d2, key = carry
        key, sub = jax.random.split(key)
        p = d2 / jnp.maximum(jnp.sum(d2), jnp.finfo(xi.dtype).tiny)
        j = jax.random.choice(sub, n, p=p)
        centres = centres.at[i].set(xi[j])
        d2 = jnp.minimum(d2, jnp.sum((xi - xi[j]) ** 2, -1))
        return centres, d2, key

    centres, _, _ = jax.lax.fori_loop(1, k, seed, (centres, d2, key))

    def lloyd(_, centres):
        lab = jnp.argmin(jnp.sum((xi[:, None, :] - centres) ** 2, -1), axis=1)
        one = jax.nn.one_hot(lab, k, dtype=xi.dtype)
        cnt = jnp.sum(one, 0)
        new = one.T @ xi / jnp.maximum(cnt, 1.0)[:, None]
        return jnp.where(cnt[:, None] > 0, new, centres)

    centres = jax.lax.fori_loop(0, n_iter, lloyd, centres)
    return jnp.argmin(jnp.sum((xi[:, None, :] - centres) ** 2, -1), axis=1)


def gmm_from_labels(xi, labels, n_components: int, reg_covar=1e-6) -> GMM:
    """M-step from hard labels: scikit-learn's initialisation from k-means labels."""
    resp = jax.nn.one_hot(labels, n_components, dtype=xi.dtype)
    return m_step(xi, resp, reg_covar)


@functools.partial(jax.jit, static_argnames=("max_iter",))
def _em(gmm0: GMM, xi, tol, reg_covar, max_iter: int):
    hist0 = jnp.zeros((max_iter,), xi.dtype)
    state0 = (gmm0, jnp.asarray(-jnp.inf, xi.dtype), jnp.asarray(0), jnp.asarray(False), hist0)

    def cond(state):
        _, _, it, conv, _ = state
        return (it < max_iter) & ~conv

    cols = _columns(xi)

    def body(state):
        gmm, prev, it, _, hist = state
        ll, gmm = _em_step(gmm, cols, reg_covar)
        conv = jnp.abs(ll - prev) < tol
        return gmm, ll, it + 1, conv, hist.at[it].set(ll)

    gmm, last, n_iter, conv, hist = jax.lax.while_loop(cond, body, state0)
    hist = jnp.where(jnp.arange(max_iter) < n_iter, hist, last)
    ll = jnp.mean(_log_sum_exp(_component_rows(gmm, cols)))
    return FitResult(gmm, ll, n_iter, conv, hist)


@functools.partial(jax.jit, static_argnames=("n_components",))
def _kmeans_init(xi, key, reg_covar, n_components: int) -> GMM:
    return gmm_from_labels(xi, _kmeans(xi, n_components, key), n_components, reg_covar)


# one compiled M-step (op by op, the first call would compile every primitive of it)
_labels_init = jax.jit(gmm_from_labels, static_argnames=("n_components",))


def fit_gmm(
    xi,
    n_components: int,
    *,
    key=None,
    max_iter: int = 100,
    tol=1e-3,
    reg_covar=1e-6,
    init="kmeans",
) -> FitResult:
    """Fit a Gaussian mixture with full covariances by EM (method §3; Calinon 2007).

    The paper's models are bivariate (human-frame positions ``(p_ln, p_lt)``, whose mixture the
    danger functions take); any dimension ``d`` fits (the danger functions refuse ``d != 2``).

    Args:
      xi: ``(n, d)`` observations, ``d >= 1``.
      n_components: ``K`` (1 <= K <= n).
      key: PRNG key for the k-means seeding (default ``PRNGKey(0)``).
      max_iter: maximum EM iterations (static).
      tol: stop when the mean log-likelihood changes by less than ``tol`` (0 runs ``max_iter``).
      reg_covar: added to every covariance diagonal (scikit-learn's default 1e-6).
      init: ``"kmeans"``; a :class:`GMMInit` or :class:`~hrdanger.models.GMM`; or ``(n,)``
        integer labels (the M-step from hard labels, as scikit-learn starts from k-means).

    Returns:
      :class:`FitResult`.
    """
    shape = np.shape(xi)
    if len(shape) != 2 or shape[1] < 1:
        raise ValueError(f"xi must have shape (n, d), got {tuple(shape)}")
    if not isinstance(n_components, (int, np.integer)) or n_components < 1:
        raise ValueError(f"n_components must be a positive integer, got {n_components!r}")
    if n_components > shape[0]:
        raise ValueError(
            f"n_components={n_components} is larger than the number of points n={shape[0]}"
        )
    if not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    check_finite("xi", xi)
    check_positive("tol", tol, allow_zero=True)
    check_positive("reg_covar", reg_covar, allow_zero=True)
    xi = jnp.asarray(xi)
    if not jnp.issubdtype(xi.dtype, jnp.floating):
        xi = xi.astype(jnp.result_type(float))
    dtype = xi.dtype
    reg = jnp.asarray(reg_covar, dtype)

    if isinstance(init, str):
        if init != "kmeans":
            raise ValueError(f"init must be 'kmeans', a GMMInit, a GMM or labels, got {init!r}")
        key = jax.random.PRNGKey(0) if key is None else key
        gmm0 = _kmeans_init(xi, key, reg, n_components=int(n_components))
    elif isinstance(init, (GMMInit, GMM)):
        gmm0 = GMM(
            weights=jnp.asarray(init.weights, dtype),
            means=jnp.asarray(init.means, dtype),
            covs=jnp.asarray(init.covs, dtype),
        )
        if gmm0.weights.shape != (n_components,):
            raise ValueError(
                f"init has {gmm0.weights.shape[0]} components, n_components={n_components}"
            )
        if gmm0.means.shape[-1] != shape[1]:
            raise ValueError(
                f"init has means of dimension {gmm0.means.shape[-1]}, xi has d={shape[1]}"
            )
    else:
        labels = jnp.asarray(init)
        if labels.shape != (shape[0],) or not jnp.issubdtype(labels.dtype, jnp.integer):
            raise ValueError(
                f"init labels must be an integer array of shape ({shape[0]},), got "
                f"{labels.dtype} {labels.shape}"
            )
        if is_concrete(labels):
            lab = np.asarray(labels)
            if lab.min() < 0 or lab.max() >= n_components:
                raise ValueError(
                    f"init labels must lie in [0, {n_components}), got range "
                    f"[{lab.min()}, {lab.max()}]"
                )
        gmm0 = _labels_init(xi, labels, n_components=int(n_components), reg_covar=reg)
    return _em(gmm0, xi, jnp.asarray(tol, dtype), reg, max_iter=int(max_iter))
