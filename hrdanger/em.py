"""Expectation-maximisation for bivariate GMMs (method §3), jit-compiled end to end.

The E-step works in the log domain (log-sum-exp responsibilities) with closed-form 2x2
inverses and determinants; the M-step follows scikit-learn's ``GaussianMixture`` exactly
(``nk + 10 eps``, centred covariances plus ``reg_covar`` on the diagonal), so from the same
initialisation both reach the same log-likelihood after the same number of iterations.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from hrdanger.models import GMM
from hrdanger.numerics import safe_log
from hrdanger.validation import check_finite, check_positive, is_concrete


class GMMInit(NamedTuple):
    """Explicit EM starting point: ``weights (K,)``, ``means (K, 2)``, ``covs (K, 2, 2)``."""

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
        """Bayesian information criterion ``-2 n LL + p log n``, ``p = 6 K - 1`` (2-D, full)."""
        n = jnp.asarray(xi).shape[0]
        p = 6 * self.gmm.n_components - 1
        return -2.0 * n * self.log_likelihood + p * jnp.log(n)


def _component_rows(gmm: GMM, x0, x1):
    """``K`` arrays ``(n,)``: ``log w_k + log N(x; mu_k, Sigma_k)`` from coordinate columns.

    One row per component in a static loop, closed-form 2x2 algebra written out per entry
    (3-9x faster than Cholesky solves on this CPU, measured): every operation is elementwise
    over the points and every reduction runs along them. The ``(n, K)`` layout, with its
    reductions over the short component axis, ran 1.3-2x slower.
    """
    rows = []
    for k in range(gmm.means.shape[0]):
        dx = x0 - gmm.means[k, 0]
        dy = x1 - gmm.means[k, 1]
        c11, c12, c22 = gmm.covs[k, 0, 0], gmm.covs[k, 0, 1], gmm.covs[k, 1, 1]
        det = c11 * c22 - c12 * c12
        maha = (c22 * dx * dx - 2.0 * c12 * dx * dy + c11 * dy * dy) / det
        log_w = safe_log(gmm.weights[k])
        rows.append(-0.5 * (maha + jnp.log(det)) - jnp.log(2.0 * jnp.pi) + log_w)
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


def e_step(gmm: GMM, xi):
    """Mean log-likelihood and ``(n, K)`` log-responsibilities of ``xi (n, 2)``."""
    rows = _component_rows(gmm, xi[:, 0], xi[:, 1])
    lse = _log_sum_exp(rows)
    return jnp.mean(lse), jnp.stack([r - lse for r in rows], axis=-1)


def _em_step(gmm: GMM, x0, x1, reg_covar):
    """One EM iteration in the per-component layout: the mean log-likelihood of ``gmm`` (its
    E-step) and the M-step's mixture, the same formulas as :func:`e_step` and
    :func:`m_step`."""
    rows = _component_rows(gmm, x0, x1)
    lse = _log_sum_exp(rows)
    eps = jnp.finfo(x0.dtype).eps
    nks, means, covs = [], [], []
    for r in rows:
        resp = jnp.exp(r - lse)
        nk = jnp.sum(resp) + 10.0 * eps
        m0, m1 = jnp.dot(resp, x0) / nk, jnp.dot(resp, x1) / nk
        dx, dy = x0 - m0, x1 - m1  # centred per component: no raw-moment cancellation
        c11 = jnp.sum(resp * dx * dx) / nk + reg_covar
        c12 = jnp.sum(resp * dx * dy) / nk
        c22 = jnp.sum(resp * dy * dy) / nk + reg_covar
        nks.append(nk)
        means.append(jnp.stack([m0, m1]))
        covs.append(jnp.stack([jnp.stack([c11, c12]), jnp.stack([c12, c22])]))
    nk = jnp.stack(nks)
    return jnp.mean(lse), GMM(
        weights=nk / jnp.sum(nk), means=jnp.stack(means), covs=jnp.stack(covs)
    )


def m_step(xi, resp, reg_covar) -> GMM:
    """Weights, means and centred covariances from ``(n, K)`` responsibilities."""
    eps = jnp.finfo(resp.dtype).eps
    nk = jnp.sum(resp, axis=0) + 10.0 * eps
    x0, x1 = xi[:, 0], xi[:, 1]
    m0 = resp.T @ x0 / nk
    m1 = resp.T @ x1 / nk
    dx = x0[:, None] - m0  # centred per component: no raw-moment cancellation far from 0
    dy = x1[:, None] - m1
    c11 = jnp.sum(resp * dx * dx, axis=0) / nk + reg_covar
    c12 = jnp.sum(resp * dx * dy, axis=0) / nk
    c22 = jnp.sum(resp * dy * dy, axis=0) / nk + reg_covar
    covs = jnp.stack([jnp.stack([c11, c12], -1), jnp.stack([c12, c22], -1)], -2)
    return GMM(weights=nk / jnp.sum(nk), means=jnp.stack([m0, m1], -1), covs=covs)


def _kmeans(xi, k: int, key, n_iter: int = 100):
    """k-means++ seeding then Lloyd iterations; returns ``(n,)`` labels."""
    n = xi.shape[0]
    k0, key = jax.random.split(key)
    first = jax.random.randint(k0, (), 0, n)
    centres = jnp.zeros((k, 2), xi.dtype).at[0].set(xi[first])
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

    x0, x1 = xi[:, 0], xi[:, 1]

    def body(state):
        gmm, prev, it, _, hist = state
        ll, gmm = _em_step(gmm, x0, x1, reg_covar)
        conv = jnp.abs(ll - prev) < tol
        return gmm, ll, it + 1, conv, hist.at[it].set(ll)

    gmm, last, n_iter, conv, hist = jax.lax.while_loop(cond, body, state0)
    hist = jnp.where(jnp.arange(max_iter) < n_iter, hist, last)
    ll = jnp.mean(_log_sum_exp(_component_rows(gmm, x0, x1)))
    return FitResult(gmm, ll, n_iter, conv, hist)


@functools.partial(jax.jit, static_argnames=("n_components",))
def _kmeans_init(xi, key, reg_covar, n_components: int) -> GMM:
    return gmm_from_labels(xi, _kmeans(xi, n_components, key), n_components, reg_covar)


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
    """Fit a bivariate GMM by EM (method §3; Calinon 2007).

    Args:
      xi: ``(n, 2)`` observations ``(p_ln, p_lt)``.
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
    if len(shape) != 2 or shape[1] != 2:
        raise ValueError(f"xi must have shape (n, 2), got {tuple(shape)}")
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
        gmm0 = gmm_from_labels(xi, labels, int(n_components), reg)
    return _em(gmm0, xi, jnp.asarray(tol, dtype), reg, max_iter=int(max_iter))
