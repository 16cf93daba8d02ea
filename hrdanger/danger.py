"""Danger index (DI) and path danger index (PDI) of method §5, in the human frame.

``danger_index`` and ``path_danger_index`` dispatch on the model's type:

- :class:`~hrdanger.models.StochasticModel` — interval mass of ``f_SM(p_lt | q_ln)``
  (paper eq. DI_lin_sto_model); PDI is the sum over sample points (eq. PDI_lin_sto_model).
- :class:`~hrdanger.models.GMR` / :class:`~hrdanger.models.MixtureGMR` — interval mass of
  ``f_GMR(p_lt | q_ln)`` (eq. DI_GMR), summed over sample points likewise.
- :class:`~hrdanger.models.GMM` — by its static ``pdi`` (:data:`~hrdanger.models.GMM_PDI`):
  ``"conditional"`` (default), the box mass of the bivariate ``f_GMM`` over the band mass of its
  longitudinal marginal (the lateral interval probability given the longitudinal interval, on
  the scale of SM and GMR), summed over sample points; ``"box"``, the box mass itself (eq. DI_GMM
  with the erratum of method §5), summed likewise; ``"line"``, the paper's exact line integral of
  the density (eq. PDI_GMM), in closed form, with the box mass as its DI. Both box integrals run
  by Gauss-Legendre along ``ln`` against the exact lateral mass.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from hrdanger.models import GMM, Model, StochasticModel, is_line_gmm, model_kind
from hrdanger.numerics import even_batch, inv_det_2x2, safe_log, safe_norm
from hrdanger.special import (
    centred_interval,
    centred_interval_x2,
    normal_interval,
    std_normal_interval,
)
from hrdanger.validation import check_finite, check_last_dim, check_positive

DEFAULT_EPS = 0.25
DEFAULT_DS = 0.1
DEFAULT_N_MAX = 64
#: Gauss-Legendre nodes along ``ln`` of the GMM box integrals, in float64 and in float32. Both
#: resolve a component whose lateral spread given ``ln`` is wider than a few millimetres to
#: 1e-12 (8 nodes on the shipped mixture, 32 on the test cases of ``sigma >= 0.05`` m to 1e-10);
#: float32 cannot hold more, and 8 nodes keep the planner's kernel 4x cheaper than 32. A nearly
#: degenerate component (correlation near 1, lateral sd of a few mm given ``ln``) makes the
#: integrand a step in ``ln``, which no node count resolves fast (``docs/engine.md``).
GL_NODES = 32
GL_NODES_F32 = 8
#: The order of the edge costs' sums over a segment's sample points: pieces of this many
#: consecutive points, each summed in order from zero, the pieces' sums added in order. The
#: gated kernels evaluate a long edge's pieces in separate columns (``schedule.PIECE_SLOTS``)
#: and the dense and small-call kernels sum in the same order, so every path gives an edge
#: the same float32 number whatever the batch it is costed in (a single piece, up to 16
#: points, is the plain sum in order).
SUM_PIECE = 16


def _gl_nodes(dtype) -> int:
    return GL_NODES if dtype == jnp.float64 else GL_NODES_F32


@functools.lru_cache(maxsize=8)
def _gauss_legendre(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return x, w


# ---------------------------------------------------------------------------------------------
# Point danger (no checks; broadcasting kernels shared by the public functions and edge_costs)
# ---------------------------------------------------------------------------------------------
def _di_sm(model: StochasticModel, q_ln, q_lt, eps):
    var = model.lateral_variance(q_ln)
    di = centred_interval(q_lt, eps, var)
    return jnp.where(q_ln >= 0.0, di, 0.0)


def _di_gmr(model, q_ln, q_lt, eps):
    beta, mean, var = model.conditional(q_ln)
    q_lt = q_lt[..., None]
    return jnp.sum(beta * normal_interval(q_lt - eps, q_lt + eps, mean, var), axis=-1)


def _di_gmm_box(gmm: GMM, q_ln, q_lt, eps, n_nodes: int | None = None):
    """Box mass ``int_{q_ln-eps}^{q_ln+eps} int_{q_lt-eps}^{q_lt+eps} f_GMM``.

    For each component, Gauss-Legendre along ``ln`` of the marginal density times the exact
    conditional mass of the ``lt`` interval: branch-free and without the four-term CDF
    cancellation of inclusion-exclusion.
    """
    dtype = jnp.result_type(q_ln, q_lt, gmm.means)
    x, w = _gauss_legendre(n_nodes or _gl_nodes(dtype))
    x, w = jnp.asarray(x, dtype), jnp.asarray(w, dtype)
    mu_ln, mu_lt = gmm.means[:, 0], gmm.means[:, 1]
    s_ln2, s_lnlt, s_lt2 = gmm.covs[:, 0, 0], gmm.covs[:, 0, 1], gmm.covs[:, 1, 1]
    ln = q_ln[..., None, None] + eps * x[:, None]  # (..., n, 1)
    d = ln - mu_ln  # (..., n, K)
    marg = jnp.exp(-0.5 * d**2 / s_ln2) / jnp.sqrt(2.0 * jnp.pi * s_ln2)
    c_mean = mu_lt + s_lnlt / s_ln2 * d
    c_var = jnp.maximum(s_lt2 - s_lnlt**2 / s_ln2, jnp.finfo(dtype).tiny)
    ql = q_lt[..., None, None]
    mass = normal_interval(ql - eps, ql + eps, c_mean, c_var)
    per_k = eps * jnp.sum(w[:, None] * marg * mass, axis=-2)  # (..., K)
    return jnp.sum(gmm.weights * per_k, axis=-1)


def _di_gmm_conditional(gmm: GMM, q_ln, q_lt, eps, n_nodes: int | None = None):
    """``P(|p_lt - q_lt| <= eps | |p_ln - q_ln| <= eps)`` under ``f_GMM``: the box mass of
    :func:`_di_gmm_box` over the band mass ``int_{q_ln-eps}^{q_ln+eps} f_GMM(p_ln) dp_ln``.

    Both integrals share the Gauss-Legendre nodes along ``ln``, so the quotient is
    ``sum_{i,k} pi_ik m_k(ln_i)``: the exact lateral masses ``m_k`` at the nodes weighted by
    ``pi = softmax(log gamma_k + log w_i + log N(ln_i; mu_ln,k, s_ln,k))`` over nodes and
    components together. A band far from every component, whose mass underflows, keeps
    well-defined weights (the nearest component's), so the index is never 0/0.
    """
    dtype = jnp.result_type(q_ln, q_lt, gmm.means)
    x, w = _gauss_legendre(n_nodes or _gl_nodes(dtype))
    x, log_w = jnp.asarray(x, dtype), jnp.asarray(np.log(w), dtype)
    mu_ln, mu_lt = gmm.means[:, 0], gmm.means[:, 1]
    s_ln2, s_lnlt, s_lt2 = gmm.covs[:, 0, 0], gmm.covs[:, 0, 1], gmm.covs[:, 1, 1]
    ln = q_ln[..., None, None] + eps * x[:, None]  # (..., n, 1)
    d = ln - mu_ln  # (..., n, K)
    log_joint = (
        log_w[:, None] + safe_log(gmm.weights) - 0.5 * (d**2 / s_ln2 + jnp.log(s_ln2))
    )  # log(w_i gamma_k N(ln_i)) up to a constant, (..., n, K)
    flat = log_joint.reshape(log_joint.shape[:-2] + (-1,))
    pi = jax.nn.softmax(flat, axis=-1).reshape(log_joint.shape)
    c_mean = mu_lt + s_lnlt / s_ln2 * d
    c_var = jnp.maximum(s_lt2 - s_lnlt**2 / s_ln2, jnp.finfo(dtype).tiny)
    ql = q_lt[..., None, None]
    mass = normal_interval(ql - eps, ql + eps, c_mean, c_var)
    return jnp.sum(pi * mass, axis=(-2, -1))


def point_danger(model, q_ln, q_lt, eps):
    """Unchecked DI at human-frame coordinates ``q_ln``, ``q_lt`` (broadcasting)."""
    kind = model_kind(model)
    if kind == "sm":
        return _di_sm(model, q_ln, q_lt, eps)
    if kind == "gmr":
        return _di_gmr(model, q_ln, q_lt, eps)
    if model.pdi == "conditional":
        return _di_gmm_conditional(model, q_ln, q_lt, eps)
    return _di_gmm_box(model, q_ln, q_lt, eps)


def _check_eps(eps):
    check_positive("eps", eps)


def danger_index(model: Model, q, eps=DEFAULT_EPS):
    """Danger index of robot positions ``q`` given in the human frame (method §5).

    The probability that the human is in the ``eps``-vicinity of ``q``: an interval mass of the
    lateral density for SM and GMR; for a GMM the box mass of the bivariate density over the band
    mass of its longitudinal marginal (``pdi="conditional"``, the default) or the box mass itself
    (``pdi="box"`` or ``"line"``, eq. DI_GMM).

    Args:
      model: ``StochasticModel``, ``GMR``, ``MixtureGMR`` or ``GMM``.
      q: ``(..., 2)`` positions ``(q_ln, q_lt)`` in the human frame [m].
      eps: vicinity half-width [m] (> 0).

    Returns:
      ``(...)`` danger indices in ``[0, 1]``.
    """
    check_last_dim("q", q, 2)
    check_finite("q", q)
    _check_eps(eps)
    model_kind(model)
    q = jnp.asarray(q)
    eps = jnp.asarray(eps, q.dtype if jnp.issubdtype(q.dtype, jnp.floating) else None)
    return _danger_index_jit(model, q, eps)


@jax.jit
def _danger_index_jit(model, q, eps):
    return even_batch(
        lambda q_ln, q_lt: point_danger(model, q_ln, q_lt, eps),
        q[..., 0],
        q[..., 1],
        scalars=(eps,),
        elementwise=True,
    )


# ---------------------------------------------------------------------------------------------
# Path danger
# ---------------------------------------------------------------------------------------------
def sample_count(length, ds, n_max: int):
    """``N = 1 + ceil(|b - a| / ds)`` capped at ``n_max`` (method §5 choice)."""
    n = 1 + jnp.ceil(length / ds)
    return jnp.clip(n, 1, n_max)


def sample_points(a, b, ds, n_max: int):
    """Uniform discretisation ``x_1 = a, ..., x_N = b`` padded to ``n_max`` points.

    Returns:
      ``points (..., n_max, 2)``, ``mask (..., n_max)`` (True for the first N points),
      ``length (...)``, ``n (...)``.
    """
    d = b - a
    length = safe_norm(d)
    n = sample_count(length, ds, n_max)
    i = jnp.arange(n_max, dtype=a.dtype)
    t = i / jnp.maximum(n - 1.0, 1.0)[..., None]
    mask = i < n[..., None]
    t = jnp.where(mask, t, 0.0)
    pts = a[..., None, :] + t[..., None] * d[..., None, :]
    return pts, mask, length, n


def sample_points_xy(a_ln, a_lt, b_ln, b_lt, ds, n_max: int):
    """:func:`sample_points` on separate coordinates, sample axis first.

    Returns ``q_ln, q_lt, mask`` of shape ``(n_max, ...)``. Putting the sample axis in front
    makes the later sums over it elementwise adds of whole batch vectors, which vectorise on the
    CPU, where a reduction over a short trailing axis does not.
    """
    d_ln, d_lt = b_ln - a_ln, b_lt - a_lt
    sq = d_ln * d_ln + d_lt * d_lt
    pos = sq > 0
    length = jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
    n = sample_count(length, ds, n_max)
    i = jnp.arange(n_max, dtype=a_ln.dtype).reshape((n_max,) + (1,) * a_ln.ndim)
    mask = i < n
    t = jnp.where(mask, i / jnp.maximum(n - 1.0, 1.0), 0.0)
    return a_ln + t * d_ln, a_lt + t * d_lt, mask


def segment_samples(a_ln, a_lt, b_ln, b_lt, ds, n_max: int):
    """Direction, length, sample count ``N`` and parameter step ``1 / (N - 1)`` of segments
    given by coordinate arrays; the length has a zero gradient at zero length."""
    d_ln, d_lt = b_ln - a_ln, b_lt - a_lt
    sq = d_ln * d_ln + d_lt * d_lt
    pos = sq > 0
    length = jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)
    n = sample_count(length, ds, n_max)
    return d_ln, d_lt, length, n, 1.0 / jnp.maximum(n - 1.0, 1.0)


def pdi_points_sum(model, a_ln, a_lt, b_ln, b_lt, eps, ds, n_max: int, combine_axis=None):
    """``sum_i DI(x_i)`` over the uniform points of each segment (eq. PDI_lin_sto_model).

    A loop over the sample slots whose every step is elementwise on the batch: no intermediate
    ``(N, ...)`` array and no reduction over a short axis (both several times slower on the CPU).
    The slots run in blocks of :func:`loop_unroll` under a ``lax.cond`` on the batch's largest
    ``N``: a block past every segment's last point is skipped, so the loop costs the samples the
    batch has, not the static cap ``n_max`` (a million segments of up to 1.5 m under the default
    cap of 64 ran 3.4x faster). The bounds stay static, so the loop is a ``scan`` and
    reverse-mode differentiable; under ``vmap`` the ``cond`` becomes a select (same numbers).

    Args:
      a_ln, a_lt, b_ln, b_lt: ``(...)`` human-frame end points.
      combine_axis: if given, the per-point danger is first combined over this axis of the batch
        as a union ``1 - prod (1 - DI)`` (see :func:`union_probability`).

    Returns:
      ``(...)`` path danger (the ``combine_axis`` removed when given).
    """
    d_ln, d_lt, _, n, step = segment_samples(a_ln, a_lt, b_ln, b_lt, ds, n_max)
    block = loop_unroll(model, n_max)
    n_hi = jnp.max(n, initial=0.0)  # the largest sample count of the batch

    def slot(i, total):
        t = i * step
        di = point_danger(model, a_ln + t * d_ln, a_lt + t * d_lt, eps)
        di = jnp.where(i < n, di, 0.0)
        if combine_axis is not None:
            di = union_probability(di, combine_axis)
        return total + di

    shape = (
        n.shape if combine_axis is None else n.shape[:combine_axis] + n.shape[combine_axis + 1 :]
    )
    zero = jnp.zeros(shape, a_ln.dtype)
    return blocked_sample_sum(slot, n_hi, block, n_max, zero, piece=SUM_PIECE)


def pdi_union_rows(model, frames, eps, ds, n_max: int):
    """:func:`pdi_points_sum` combined as a union over a few humans given one by one:
    ``frames`` is a sequence of ``(a_ln, a_lt, b_ln, b_lt)``, each ``(...)``, one per human.

    The union's terms in :func:`union_probability`'s order, every human's danger elementwise
    on the batch: the dense edge-cost kernel's path for fewer humans than a vector holds. On a
    ``(..., H)`` layout with a short human axis XLA's CPU code vectorises poorly (200,000
    segments x 5 humans: 283 ms, against 155 ms with 16 humans and 36 ms one by one).

    Returns:
      ``(...)`` path danger: ``pdi_points_sum(..., combine_axis=...)``'s sums, to the last bit
      in which XLA rounds the two layouts' fused multiply-adds differently.
    """
    samples = [segment_samples(*f, ds, n_max) for f in frames]  # (d_ln, d_lt, _, n, step)
    n_hi = jnp.max(jnp.stack([jnp.max(x[3], initial=0.0) for x in samples]))
    zero = jnp.zeros(jnp.shape(frames[0][0]), frames[0][0].dtype)

    def slot(i, total):
        union, survive = zero, zero + 1.0  # 0 + p_0 * 1 and 1 (1 - p_0): union_probability's
        for (a_ln, a_lt, _, _), (d_ln, d_lt, _, n, step) in zip(frames, samples):
            t = i * step
            p = jnp.where(i < n, point_danger(model, a_ln + t * d_ln, a_lt + t * d_lt, eps), 0.0)
            union, survive = union + p * survive, survive * (1.0 - p)
        return total + union

    block = loop_unroll(model, n_max)
    return blocked_sample_sum(slot, n_hi, block, n_max, zero, piece=SUM_PIECE)


def sm_variance_coefficients(model: StochasticModel):
    """``(c1, c2, c3)`` with ``2 sigma_p^2(k) = k (c1 + k (c2 + k c3))``: the closed form of
    :meth:`~hrdanger.models.StochasticModel.position_variance_steps` expanded in the step index
    ``k``, doubled (the ``erfc`` arguments are over ``sqrt(2 var)``). With ``c = dt^4
    sigma2_lt / 6``: ``sigma_p^2 = c (2k^3 - 3k^2 + k) + sigma2_v0 dt^2 k^2``."""
    c = model.dt**4 * model.sigma2_lt / 6.0
    return 2.0 * c, 2.0 * (model.sigma2_v0 * model.dt**2 - 3.0 * c), 4.0 * c


def sm_points_sum(model: StochasticModel, a_ln, a_lt, b_ln, b_lt, eps, ds, n_max: int):
    """:func:`pdi_points_sum` for the SM, with everything that does not depend on the sample
    index ``i`` computed once per segment: what ``path_danger_index`` runs for the SM.

    The edge-cost kernels keep the per-point form of :func:`pdi_points_sum`: the dense kernel
    and the gated group kernels then round alike in float32 (a sample 1 mm from a person's path
    turns one ulp of ``q_lt`` into about 1e-5 of DI), so the two paths give the same numbers.

    Along a segment the step index is affine in ``i``, ``k_i = k_0 + i dk`` (``k = q_ln / (v_ln
    dt)``, the arrival time in model steps), and so is ``q_lt``; the doubled lateral variance
    is the cubic ``w_i = max(k_i (c1 + k_i (c2 + k_i c3)), 2 var_min)``
    (:func:`sm_variance_coefficients`). Each sample then costs one ``rsqrt``, the two ``erfc``
    of :func:`~hrdanger.special.centred_interval_x2` and one select for its two masks (behind
    the human, ``k_i < 0``, and past the segment's last point, ``i >= N``). The loop sums
    ``2 DI`` and halves once.

    Args:
      a_ln, a_lt, b_ln, b_lt: ``(...)`` human-frame end points.

    Returns:
      ``(...)`` path danger.
    """
    d_ln, d_lt, _, n, step = segment_samples(a_ln, a_lt, b_ln, b_lt, ds, n_max)
    block = loop_unroll(model, n_max)
    n_hi = jnp.max(n, initial=0.0)  # the largest sample count of the batch
    inv = 1.0 / (model.v_ln * model.dt)
    k0, dk = a_ln * inv, (step * d_ln) * inv
    dy = step * d_lt
    c1, c2, c3 = sm_variance_coefficients(model)
    w_min = 2.0 * model.var_min

    def slot(i, total):
        k = k0 + i * dk
        w = jnp.maximum(k * (c1 + k * (c2 + k * c3)), w_min)
        di2 = centred_interval_x2(jnp.abs(a_lt + i * dy), eps, jax.lax.rsqrt(w))
        return total + jnp.where((k >= 0.0) & (i < n), di2, 0.0)

    return 0.5 * blocked_sample_sum(slot, n_hi, block, n_max, jnp.zeros(n.shape, a_ln.dtype))


def blocked_sample_sum(slot, n_hi, block: int, n_max: int, total, piece: int | None = None):
    """``slot(i, total)`` over the sample slots ``i = 0 .. n_max - 1`` in blocks of ``block``
    (static), each block under a ``lax.cond`` that skips it once ``i0 >= n_hi`` (the batch's
    largest sample count, traced): the sample loop of :func:`pdi_points_sum` and of the timed
    index, which costs the samples the batch has, not the static cap.

    With ``piece`` (a multiple of ``block``), the slots are summed in pieces of that many,
    each from zero, and the pieces' sums added to ``total`` in order (:data:`SUM_PIECE`)."""

    def blocks(j, total, first=0):
        i0 = first + j * block

        def run(total):
            for u in range(block):
                total = slot(i0 + u, total)
            return total

        return jax.lax.cond(i0 < n_hi, run, lambda total: total, total)

    if piece is None or n_max <= piece:  # one piece: the plain sum in order
        return jax.lax.fori_loop(0, -(-n_max // block), blocks, total)
    if piece % block:
        raise ValueError(f"piece must be a multiple of block; got {piece} and {block}")

    def pieces(p, total):
        part = jax.lax.fori_loop(
            0, piece // block, lambda j, acc: blocks(j, acc, p * piece), jnp.zeros_like(total)
        )
        return total + part

    return jax.lax.fori_loop(0, -(-n_max // piece), pieces, total)


def loop_unroll(model, n_max: int) -> int:
    """Sample slots per block of the sample loop: the SM body is small, so several slots in one
    block let XLA fuse them into one pass; the GMR/GMM bodies are K-wide and would bloat
    compilation. Four SM slots, not eight: ``jax.jit(path_danger_index)`` on a million
    segments of 0.1-1.5 m took 14.8-15.8 ms against 17.1-18.8 ms with eight (and the dense
    edge-cost kernel 155 against 166 ms on 200,000 segments x 16 humans), the same sums."""
    return min(n_max, 4) if model_kind(model) == "sm" else 1


def union_probability(p, axis: int):
    """``1 - prod_h (1 - p_h)`` along ``axis`` as ``sum_h p_h prod_{h' < h} (1 - p_h')``.

    Every term is non-negative, so small probabilities keep full relative precision and a
    single human gives back exactly its own ``p``.
    """
    # A static Python loop over the (small) human axis: elementwise and fused by XLA, where a
    # cumprod would lower to a slow windowed reduction.
    p = jnp.moveaxis(p, axis, 0)
    union = p[0]
    survive = 1.0 - p[0]
    for h in range(1, p.shape[0]):
        union = union + p[h] * survive
        survive = survive * (1.0 - p[h])
    return union


def pdi_gmm_line(gmm: GMM, a, b):
    """Closed-form line integral ``int_0^1 f_GMM(a + s (b - a)) |b - a| ds`` (eq. PDI_GMM).

    Along the line each component is a 1-D Gaussian in ``s``: with ``P = Sigma^-1``,
    ``u = a - mu``, ``A = d'Pd``, ``B = d'Pu``, ``C = u'Pu``, ``m = C - B^2 / A``,
    ``I_k = |d| / sqrt(A) exp(-m / 2) / sqrt(2 pi |Sigma|) (Phi(z1) - Phi(z0))``,
    ``z0 = B / sqrt(A)``, ``z1 = (A + B) / sqrt(A)``; zero (value and gradient) when ``d = 0``.

    Args:
      gmm: the mixture.
      a, b: ``(..., 2)`` segment end points in the human frame.

    Returns:
      ``(...)`` path danger indices ``>= 0``.
    """
    inv, det = inv_det_2x2(gmm.covs)
    d = (b - a)[..., None, :]  # (..., 1, 2)
    u = a[..., None, :] - gmm.means  # (..., K, 2)
    Pd = jnp.einsum("kij,...kj->...ki", inv, jnp.broadcast_to(d, u.shape))
    A = jnp.sum(d * Pd, -1)
    B = jnp.sum(u * Pd, -1)
    C = jnp.einsum("...ki,kij,...kj->...k", u, inv, u)
    ok = A > 0
    A_s = jnp.where(ok, A, 1.0)
    sqA = jnp.sqrt(A_s)
    m = jnp.maximum(C - B**2 / A_s, 0.0)
    z0 = B / sqA
    z1 = (A_s + B) / sqA
    length = safe_norm(b - a)[..., None]
    val = length / sqA * jnp.exp(-0.5 * m) / jnp.sqrt(2.0 * jnp.pi * det)
    val = val * std_normal_interval(z0, z1)
    val = jnp.where(ok, val, 0.0)
    return jnp.sum(gmm.weights * val, axis=-1)


def path_danger_index(
    model: Model, a, b, eps=DEFAULT_EPS, ds=DEFAULT_DS, n_max: int = DEFAULT_N_MAX
):
    """Path danger index of straight segments from ``a`` to ``b`` in the human frame (method §5).

    - SM, GMR: ``PDI = sum_{i=1..N} DI(x_i)`` over ``N = 1 + ceil(|b - a| / ds)`` uniformly
      spaced points from ``a`` to ``b``, ``N`` capped at ``n_max`` (paper eq. PDI_lin_sto_model).
    - GMM with ``pdi="conditional"`` (default) or ``"box"``: the same sum over the same points
      of its DI (:func:`danger_index`); with ``pdi="line"`` the paper's
      ``PDI = int_0^1 f_GMM(r(s)) |b - a| ds`` in closed form (eq. PDI_GMM), ``eps`` and ``ds``
      unused. The line integral is a density per metre, about 45x smaller than the sums on the
      same segment; the box sum is a joint probability, about 14x smaller (``docs/method.md``).

    Args:
      model: ``StochasticModel``, ``GMR``, ``MixtureGMR`` or ``GMM``.
      a, b: ``(..., 2)`` segment end points ``(q_ln, q_lt)``; broadcast together.
      eps: vicinity half-width [m] (> 0).
      ds: sample spacing [m] (> 0).
      n_max: static cap on the number of sample points.

    Returns:
      ``(...)`` path danger indices ``>= 0``.
    """
    for name, x in (("a", a), ("b", b)):
        check_last_dim(name, x, 2)
        check_finite(name, x)
    _check_eps(eps)
    check_positive("ds", ds)
    a, b = jnp.broadcast_arrays(jnp.asarray(a), jnp.asarray(b))
    model_kind(model)
    # jitted, so that eager calls reuse one compiled sample loop instead of retracing it
    return _path_danger_index_jit(model, a, b, eps, ds, n_max=n_max)


@functools.partial(jax.jit, static_argnames=("n_max",))
def _path_danger_index_jit(model, a, b, eps, ds, n_max: int):
    if is_line_gmm(model):
        return pdi_gmm_line(model, a, b)
    sum_points = sm_points_sum if model_kind(model) == "sm" else pdi_points_sum

    def run(*ends):
        return sum_points(model, *ends, eps, ds, n_max)

    return even_batch(run, a[..., 0], a[..., 1], b[..., 0], b[..., 1], scalars=(eps, ds))
