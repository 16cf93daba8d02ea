"""Independent NumPy/SciPy implementations of the engine's formulas.

Written from method §2-5 without reusing the JAX code: the tests compare the engine with these
(and with scikit-learn / ``gmr`` / ``scipy.integrate`` directly). Two kinds:

- **Oracles**, float64 and as plain as the formulas: :func:`edge_costs_sm` evaluates every
  segment-human pair densely, with the interval mass of :func:`interval_mass`.
- **Baselines**, written as a NumPy user who wants speed would write them, in the dtype of their
  inputs (float32 like the engine, or float64): :func:`path_danger_index_sm` (the dense PDI of
  human-frame segments, only the valid sample points) and :func:`edge_costs_sm_gated` (the
  region gate first, then only the gated pairs' points), both with the symmetric two-``ndtr``
  form of :func:`centred_interval_mass`. The engine benchmark (``planner.app.engine_bench``)
  times these; the tests check them against the oracles.
"""

from __future__ import annotations

import numpy as np
from scipy import special, stats


def sm_variance(p_ln, v_ln=1.2, dt=0.1, sigma2_lt=0.5, var_min=1e-6, sigma2_v0=0.0):
    """``max(dt^4 s2 (k-1) k (2k-1) / 6 + s2v0 (k dt)^2, var_min)`` with ``k = p_ln / (v dt)``."""
    k = np.asarray(p_ln, float) / (v_ln * dt)
    var = dt**4 * sigma2_lt * (k - 1) * k * (2 * k - 1) / 6 + sigma2_v0 * (k * dt) ** 2
    return np.maximum(var, var_min)


def interval_mass(lo, hi, mean, sd):
    """``P(lo <= X <= hi)``, ``X ~ N(mean, sd^2)``, using SciPy's ``ndtr`` on the lower side of
    the mean and its complement on the upper side."""
    zl = (np.asarray(lo) - mean) / sd
    zh = (np.asarray(hi) - mean) / sd
    upper = zl > 0
    lower_side = special.ndtr(zh) - special.ndtr(zl)
    upper_side = special.ndtr(-zl) - special.ndtr(-zh)
    return np.where(upper, upper_side, lower_side)


def centred_interval_mass(q, eps, sd):
    """``P(|X - q| <= eps)``, ``X ~ N(0, sd^2)``: ``ndtr((eps - |q|) / sd) - ndtr(-(|q| + eps) /
    sd)``, two ``ndtr`` calls and no branch (the interval reflected to ``|q|``, both terms on the
    lower side, so nothing cancels in the tail). Computed in the dtype of the inputs."""
    aq = np.abs(q)
    inv = 1 / sd
    return special.ndtr((eps - aq) * inv) - special.ndtr(-(aq + eps) * inv)


def di_sm(q_ln, q_lt, eps=0.25, **params):
    """``P(|p_lt - q_lt| <= eps | p_ln = q_ln)`` under the SM; 0 behind the human."""
    sd = np.sqrt(sm_variance(q_ln, **params))
    di = interval_mass(q_lt - eps, q_lt + eps, 0.0, sd)
    return np.where(np.asarray(q_ln) >= 0, di, 0.0)


def gmm_pdf(weights, means, covs, x):
    """The mixture density ``sum_k w_k N(x; mu_k, Sigma_k)`` at ``x (..., d)`` from SciPy's
    multivariate normal densities (``weights (K,)``, ``means (K, d)``, ``covs (K, d, d)``)."""
    parts = zip(np.asarray(weights), np.asarray(means), np.asarray(covs))
    return sum(w * stats.multivariate_normal(m, c).pdf(x) for w, m, c in parts)


def gmr_conditional(weights, means, covs, p_ln):
    """Conditional mixture of ``p_lt`` given ``p_ln (...)``: ``beta, mean (..., K)``, ``var``."""
    p = np.asarray(p_ln, float)[..., None]
    s_ln2 = covs[:, 0, 0]
    log_w = np.log(weights) - 0.5 * (p - means[:, 0]) ** 2 / s_ln2 - 0.5 * np.log(2 * np.pi * s_ln2)
    beta = np.exp(log_w - special.logsumexp(log_w, axis=-1, keepdims=True))
    mean = means[:, 1] + covs[:, 0, 1] / s_ln2 * (p - means[:, 0])
    var = covs[:, 1, 1] - covs[:, 0, 1] ** 2 / s_ln2
    return beta, mean, var


def di_gmr(weights, means, covs, q_ln, q_lt, eps=0.25):
    beta, mean, var = gmr_conditional(weights, means, covs, q_ln)
    ql = np.asarray(q_lt)[..., None]
    return np.sum(beta * interval_mass(ql - eps, ql + eps, mean, np.sqrt(var)), axis=-1)


def to_human_frame(points, poses):
    dx = points[..., 0] - poses[..., 0]
    dy = points[..., 1] - poses[..., 1]
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    return np.stack([c * dx + s * dy, -s * dx + c * dy], -1)


def sm_region(v_ln=1.2, horizon=4.0, n=16, n_sigma=3.0, **params):
    """The SM region's convex hull in the human frame, by SciPy's ``ConvexHull``."""
    from scipy.spatial import ConvexHull

    p = np.linspace(0.0, v_ln * horizon, n)
    half = n_sigma * np.sqrt(sm_variance(p, v_ln=v_ln, **params))
    pts = np.concatenate([np.stack([p, -half], -1), np.stack([p, half], -1)])
    hull = ConvexHull(pts)
    return pts[hull.vertices]  # counter-clockwise


def segments_hit_convex(a, b, poly):
    """Separating-axis test of segments ``(..., 2)`` against a convex polygon ``(M, 2)``."""
    e = np.roll(poly, -1, axis=0) - poly
    axes = np.concatenate([np.stack([-e[:, 1], e[:, 0]], -1)])
    d = b - a
    seg_axis = np.stack([-d[..., 1], d[..., 0]], -1)
    hit = np.ones(a.shape[:-1], bool)
    for ax in axes:
        pa, pb = a @ ax, b @ ax
        pp = poly @ ax
        hit &= ~((np.maximum(pa, pb) < pp.min()) | (np.minimum(pa, pb) > pp.max()))
    pp = np.einsum("...i,mi->...m", seg_axis, poly)
    ps = np.einsum("...i,...i->...", seg_axis, a)
    hit &= ~((pp.max(-1) < ps) | (pp.min(-1) > ps))
    return hit


def edge_costs_sm(
    starts, ends, humans, eps=0.25, ds=0.1, n_max=64, horizon=4.0, combine="union", **params
):
    """Vectorised NumPy SM edge costs (method §5, §7): region gating, union / sum / mean.

    Args:
      starts, ends: ``(E, 2)`` world segments; humans: ``(H, 3)`` poses.

    Returns:
      ``(cost (E,), pdi (E,))``.
    """
    v_ln = params.get("v_ln", 1.2)
    poly = sm_region(v_ln=v_ln, horizon=horizon, **{k: v for k, v in params.items() if k != "v_ln"})
    a = to_human_frame(starts[:, None, :], humans[None])  # (E, H, 2)
    b = to_human_frame(ends[:, None, :], humans[None])
    gate = segments_hit_convex(a, b, poly)
    length = np.linalg.norm(ends - starts, axis=-1)
    n = np.minimum(1 + np.ceil(length / ds), n_max)
    i = np.arange(n_max)
    t = i / np.maximum(n - 1, 1)[:, None]  # (E, N)
    mask = i < n[:, None]
    pts = a[:, :, None, :] + t[:, None, :, None] * (b - a)[:, :, None, :]  # (E, H, N, 2)
    di = di_sm(pts[..., 0], pts[..., 1], eps, **params)
    di = np.where(gate[..., None] & mask[:, None, :], di, 0.0)
    if combine == "union":
        pdi = np.sum(1.0 - np.prod(1.0 - di, axis=1), axis=-1)
    elif combine == "sum":
        pdi = di.sum(axis=(1, 2))
    else:
        pdi = di.sum(axis=(1, 2)) / humans.shape[0]
    return length * (1 + pdi), pdi


def _float_dtype(*xs):
    """float32 when every input is float32 (the engine's dtype), else float64."""
    return np.float32 if all(np.asarray(x).dtype == np.float32 for x in xs) else np.float64


def _flat_samples(a, b, n):
    """The valid sample points of segments ``a, b (M, 2)`` with ``n (M,)`` points each (method
    §5), as one flat list: ``(q_ln, q_lt)`` of every point, its segment, its slot ``i`` in
    ``0..n-1`` and the index of each segment's first point."""
    d = b - a
    first = np.cumsum(n) - n
    seg = np.repeat(np.arange(len(n)), n)
    slot = np.arange(int(n.sum())) - first[seg]
    t = slot.astype(a.dtype) / np.maximum(n - 1, 1).astype(a.dtype)[seg]
    return a[seg, 0] + t * d[seg, 0], a[seg, 1] + t * d[seg, 1], seg, slot, first


def _sample_count(length, ds, n_max):
    return np.clip(1 + np.ceil(length / ds), 1, n_max).astype(np.int64)


def _di_sm_fast(
    q_ln, q_lt, eps, dtype, v_ln=1.2, dt=0.1, sigma2_lt=0.5, var_min=1e-6, sigma2_v0=0.0
):
    """DI_SM by :func:`centred_interval_mass`, every step in ``dtype`` (0 behind the human)."""
    c = dtype(dt**4 * sigma2_lt / 6)
    k = q_ln * dtype(1 / (v_ln * dt))
    var = c * (k - 1) * k * (2 * k - 1) + dtype(sigma2_v0 * dt * dt) * k * k
    sd = np.sqrt(np.maximum(var, dtype(var_min)))
    di = centred_interval_mass(q_lt, dtype(eps), sd)
    return np.where(q_ln >= 0, di, dtype(0))


def path_danger_index_sm(a, b, eps=0.25, ds=0.1, n_max=64, **params):
    """Vectorised NumPy/SciPy PDI_SM of human-frame segments (method §5), the baseline of
    ``jax.jit(hd.path_danger_index)``: ``sum_i DI_SM(x_i)`` over the ``N = min(1 + ceil(|b - a| /
    ds), n_max)`` points of each segment, evaluated on the valid points only (one flat array, no
    padding to ``n_max``) and summed per segment by ``np.add.reduceat``.

    Args:
      a, b: ``(M, 2)`` segment end points ``(q_ln, q_lt)``; float32 in, float32 arithmetic.

    Returns:
      ``(M,)`` PDI.
    """
    dtype = _float_dtype(a, b)
    a, b = np.asarray(a, dtype), np.asarray(b, dtype)
    n = _sample_count(np.sqrt(np.sum((b - a) ** 2, axis=-1)), ds, n_max)
    q_ln, q_lt, _, _, first = _flat_samples(a, b, n)
    di = _di_sm_fast(q_ln, q_lt, eps, dtype, **params)
    return np.add.reduceat(di, first) if len(first) else np.zeros(0, dtype)


def edge_costs_sm_gated(
    starts, ends, humans, eps=0.25, ds=0.1, n_max=64, horizon=4.0, combine="union", **params
):
    """:func:`edge_costs_sm` as a NumPy user who wants speed writes it: the region gate first,
    then the sample points of the gated (segment, human) pairs only, DI_SM by the two-``ndtr``
    form, the union per sample point as ``-expm1(sum_h log1p(-DI_h))`` over a ``bincount``, in
    the dtype of the inputs (float32 like the engine, or float64).

    Args:
      starts, ends: ``(E, 2)`` world segments; humans: ``(H, 3)`` poses.

    Returns:
      ``(cost (E,), pdi (E,))``, equal to :func:`edge_costs_sm`'s (tested at 1e-12 in float64).
    """
    dtype = _float_dtype(starts, ends)
    starts, ends = np.asarray(starts, dtype), np.asarray(ends, dtype)
    humans = np.asarray(humans, dtype)
    v_ln = params.get("v_ln", 1.2)
    poly = sm_region(v_ln=v_ln, horizon=horizon, **{k: v for k, v in params.items() if k != "v_ln"})
    e_idx, h_idx = np.nonzero(
        segments_hit_convex(
            to_human_frame(starts[:, None, :], humans[None]),
            to_human_frame(ends[:, None, :], humans[None]),
            poly.astype(dtype),
        )
    )
    length = np.sqrt(np.sum((ends - starts) ** 2, axis=-1))
    n = _sample_count(length, ds, n_max)  # from the world-frame length, as the oracle
    a = to_human_frame(starts[e_idx], humans[h_idx])
    b = to_human_frame(ends[e_idx], humans[h_idx])
    q_ln, q_lt, pair, slot, _ = _flat_samples(a, b, n[e_idx])
    di = _di_sm_fast(q_ln, q_lt, eps, dtype, **params)
    edge = e_idx[pair]
    n_edges = len(starts)
    if combine == "union":
        # 1 - prod_h (1 - DI_h) per (edge, sample slot), the product as a sum of logs
        with np.errstate(divide="ignore"):  # DI = 1 in float32: log 0 = -inf, a union of 1
            log_survive = np.log1p(-di)
        log_survive = np.bincount(edge * n_max + slot, log_survive, minlength=n_edges * n_max)
        pdi = np.sum(-np.expm1(log_survive).reshape(n_edges, n_max), axis=1)
    else:
        pdi = np.bincount(edge, di, minlength=n_edges)
        if combine == "mean":
            pdi = pdi / humans.shape[0]
    pdi = pdi.astype(dtype)
    return length * (1 + pdi), pdi
