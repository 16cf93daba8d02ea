"""World-frame edge costs in bulk (SPEC §5, §7): ``cost = |b - a| (1 + PDI)``.

One call costs ``E`` segments against ``H`` humans: each segment is moved into each human's
frame, gated by that human's future region, and the per-human dangers are combined by one of
three named rules. Eager callers get padded, bucketed shapes (powers of two), so a planner
whose edge count changes every step triggers a bounded number of compilations.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from hrdanger._validate import (
    check_finite,
    check_last_dim,
    check_option,
    check_positive,
    is_concrete,
)
from hrdanger.danger import (
    DEFAULT_DS,
    DEFAULT_EPS,
    DEFAULT_N_MAX,
    _model_kind,
    _safe_norm,
    loop_unroll,
    pdi_gmm_line,
    pdi_points_sum,
    point_danger,
    sample_points,
    segment_samples,
)
from hrdanger.regions import DEFAULT_HORIZON, region_polygon, segment_hits_polygon_xy


def _frames_xy(starts, ends, humans):
    """Segment end points in the humans' frames as separate ``(...)`` coordinate arrays.

    ``starts, ends (..., 2)`` and ``humans (..., 3)`` broadcast; nothing is stacked on a
    trailing axis of size 2, which keeps the hot loops vectorised.
    """
    c, s = jnp.cos(humans[..., 2]), jnp.sin(humans[..., 2])
    ax, ay = starts[..., 0] - humans[..., 0], starts[..., 1] - humans[..., 1]
    bx, by = ends[..., 0] - humans[..., 0], ends[..., 1] - humans[..., 1]
    return c * ax + s * ay, -s * ax + c * ay, c * bx + s * by, -s * bx + c * by


COMBINE = ("union", "sum", "mean")


def bucket_size(n: int, minimum: int = 64) -> int:
    """Smallest power of two ``>= max(n, minimum)``: the padded batch size for ``n`` items."""
    n = max(int(n), int(minimum), 1)
    return 1 << (n - 1).bit_length()


def union_probability(p, axis: int):
    """``1 - prod_h (1 - p_h)`` along ``axis`` as ``sum_h p_h prod_{h' < h} (1 - p_h')``.

    Every term is non-negative, so small probabilities keep full relative precision and a
    single human gives back exactly its own ``p``.
    """
    # A static Python loop over the (small) human axis: elementwise and fused by XLA, where a
    # cumprod would lower to a slow windowed reduction.
    p = jnp.moveaxis(p, axis, 0)
    union = jnp.zeros_like(p[0])
    survive = jnp.ones_like(p[0])
    for h in range(p.shape[0]):
        union = union + p[h] * survive
        survive = survive * (1.0 - p[h])
    return union


def _trapezoid_weights(mask, n):
    """Trapezoid weights over ``t in [0, 1]`` for the first ``n`` of ``mask``'s points."""
    idx = jnp.arange(mask.shape[-1])
    step = 1.0 / jnp.maximum(n - 1.0, 1.0)
    end = (idx == 0) | (idx == (n - 1.0)[..., None])
    w = jnp.where(end, 0.5, 1.0) * step[..., None]
    return jnp.where(mask & (n[..., None] > 1), w, 0.0)


def _kernel(model, starts, ends, humans, human_mask, eps, ds, horizon, combine, n_max):
    """Unchecked kernel: ``starts, ends (E, 2)``, ``humans (H, 3)``, ``human_mask (H,)``."""
    kind = _model_kind(model)
    dtype = starts.dtype
    poly = region_polygon(model, horizon).astype(dtype)
    a_ln, a_lt, b_ln, b_lt = _frames_xy(starts[:, None, :], ends[:, None, :], humans[None])
    gate = segment_hits_polygon_xy(a_ln, a_lt, b_ln, b_lt, poly) & human_mask[None, :]  # (E, H)
    length = _safe_norm(ends - starts)
    n_active = jnp.maximum(jnp.sum(human_mask), 1).astype(dtype)

    if kind == "gmm":
        a = jnp.stack([a_ln, a_lt], -1)
        b = jnp.stack([b_ln, b_lt], -1)
        per_h = jnp.where(gate, pdi_gmm_line(model, a, b), 0.0)  # (E, H)
        total = jnp.sum(per_h, axis=1)
        if combine == "sum":
            pdi = total
        elif combine == "mean":
            pdi = total / n_active
        else:
            # Union of the eps-box probabilities p_h ~ (2 eps)^2 f_h along the segment: the exact
            # closed-form sum minus a quadrature of the (second-order) overlap correction
            # sum_h p_h - union(p); the correction vanishes identically for one human.
            pts, mask, _, n = sample_points(a, b, ds, n_max)  # (E, H, N, 2): GMM, not hot
            area = (2.0 * eps) ** 2
            p = jnp.minimum(area * model.pdf(pts), 1.0)
            p = jnp.where(gate[..., None] & mask, p, 0.0)
            corr = jnp.sum(p, axis=1) - union_probability(p, axis=1)  # (E, N)
            w = _trapezoid_weights(mask[:, 0], n[:, 0])
            pdi = jnp.maximum(total - length * jnp.sum(w * corr, axis=-1) / area, 0.0)
    else:
        # gated-out pairs are moved far behind their human, where the danger is exactly 0
        far = jnp.asarray(-1e6, a_ln.dtype)
        a_ln, b_ln = jnp.where(gate, a_ln, far), jnp.where(gate, b_ln, far)
        if combine == "union":
            pdi = pdi_points_sum(model, a_ln, a_lt, b_ln, b_lt, eps, ds, n_max, combine_axis=1)
        else:
            pdi = jnp.sum(pdi_points_sum(model, a_ln, a_lt, b_ln, b_lt, eps, ds, n_max), axis=1)
            if combine == "mean":
                pdi = pdi / n_active
    return length * (1.0 + pdi), pdi


edge_costs_kernel = jax.jit(_kernel, static_argnames=("combine", "n_max"))


@jax.jit
def _gate_kernel(poly, starts, ends, humans, human_mask):
    """``(E, H)`` whether each segment meets each (counted) human's region."""
    a_ln, a_lt, b_ln, b_lt = _frames_xy(starts[:, None, :], ends[:, None, :], humans[None])
    return segment_hits_polygon_xy(a_ln, a_lt, b_ln, b_lt, poly) & human_mask[None, :]


def _pair_kernel(model, starts, ends, humans, c_idx, valid, eps, ds, n_active, combine, n_max):
    """Path danger of the gated (edge, human) pairs only, reduced onto their edges.

    Args:
      starts, ends: ``(P, 2)`` the segment of each pair; humans ``(P, 3)`` its human.
      c_idx: ``(P,)`` sorted index of the pair's edge among the edges that have pairs (there are
        at most ``P`` of them, so the output has ``P`` slots and the kernel one static shape per
        pair bucket); ``valid`` masks padding.

    Returns:
      ``(P,)`` PDI per edge slot. The union is accumulated as ``sum_h log(1 - DI_h)`` per sample
      slot (a sorted segment sum over each edge's pairs), then ``1 - exp(.)``: exact for one
      human to rounding.
    """
    n_edges = starts.shape[0]
    gmm = _model_kind(model) == "gmm"
    a_ln, a_lt, b_ln, b_lt = _frames_xy(starts, ends, humans)  # (P,)
    seg = functools.partial(
        jax.ops.segment_sum, segment_ids=c_idx, num_segments=n_edges, indices_are_sorted=True
    )
    if gmm:  # closed-form line integral per pair (eq. PDI_GMM)
        a = jnp.stack([a_ln, a_lt], -1)
        b = jnp.stack([b_ln, b_lt], -1)
        per_pair = pdi_gmm_line(model, a, b)
    if combine != "union":
        if not gmm:
            per_pair = pdi_points_sum(model, a_ln, a_lt, b_ln, b_lt, eps, ds, n_max)
        pdi = seg(jnp.where(valid, per_pair, 0.0))
        return pdi / n_active if combine == "mean" else pdi
    d_ln, d_lt, length, n, step = segment_samples(a_ln, a_lt, b_ln, b_lt, ds, n_max)
    area = (2.0 * eps) ** 2

    def body(i, pdi):
        t = i * step
        q_ln, q_lt = a_ln + t * d_ln, a_lt + t * d_lt
        on = (i < n) & valid
        if gmm:  # eps-box probabilities along the segment (see _kernel's GMM union)
            p = jnp.minimum(area * model.pdf(jnp.stack([q_ln, q_lt], -1)), 1.0)
        else:
            p = point_danger(model, q_ln, q_lt, eps)
        p = jnp.where(on, p, 0.0)
        union = -jnp.expm1(seg(jnp.log1p(-p)))
        if not gmm:
            return pdi + union
        # trapezoid weight of slot i (same n and length for every pair of one edge)
        w = jnp.where((i == 0) | (i == n - 1), 0.5, 1.0) * step * length / area
        w = jnp.where(on & (n > 1), w, 0.0)
        w_edge = jax.ops.segment_max(w, c_idx, num_segments=n_edges, indices_are_sorted=True)
        w_edge = jnp.maximum(w_edge, 0.0)  # empty slots give -inf
        return pdi - (seg(w * p) - w_edge * union)  # minus the overlap correction of slot i

    if gmm:
        pdi = seg(jnp.where(valid, per_pair, 0.0))
        pdi = jax.lax.fori_loop(0, n_max, body, pdi)
        return jnp.maximum(pdi, 0.0)
    pdi = jnp.zeros((n_edges,), a_ln.dtype)
    return jax.lax.fori_loop(0, n_max, body, pdi, unroll=loop_unroll(model, n_max))


_region_polygon_jit = jax.jit(region_polygon)
pair_kernel = jax.jit(_pair_kernel, static_argnames=("combine", "n_max"))


def _compact_polygon(poly: np.ndarray) -> np.ndarray:
    """Drop repeated vertices of a padded polygon, then pad to a power-of-two vertex count."""
    keep = np.r_[True, np.any(poly[1:] != poly[:-1], axis=1)]
    if keep.sum() > 1 and np.all(poly[0] == poly[-1]):
        keep[-1] = False
    v = poly[keep]
    m = bucket_size(len(v), minimum=4)
    return np.concatenate([v, np.repeat(v[-1:], m - len(v), axis=0)])


SMALL_CHUNK = 2048
LARGE_CHUNK = 32768


def chunk_size(n: int) -> int:
    """Fixed batch size of the eager kernels: every call runs the same compiled kernel over
    ``ceil(n / chunk)`` chunks, so a caller whose sizes change every step (a replanner) compiles
    each kernel once, not once per size bucket. Two sizes keep small calls cheap."""
    return LARGE_CHUNK if n >= 4 * LARGE_CHUNK else SMALL_CHUNK


def _edge_chunks(s, e):
    """Yield ``(k, starts, ends)``: the edges in zero-padded chunks of the fixed size."""
    n = s.shape[0]
    c = chunk_size(n)
    for lo in range(0, max(n, 1), c):
        hi = min(lo + c, n)
        sc = np.zeros((c, 2), s.dtype)
        ec = np.zeros((c, 2), s.dtype)
        sc[: hi - lo], ec[: hi - lo] = s[lo:hi], e[lo:hi]
        yield hi - lo, sc, ec


def _gate_chunks(poly, s, e, h_p, m_p):
    """``(E, H_pad)`` gate of every pair, in fixed-size edge chunks."""
    # every chunk is dispatched before any is read back (JAX runs them asynchronously)
    out = [(k, _gate_kernel(poly, sc, ec, h_p, m_p)) for k, sc, ec in _edge_chunks(s, e)]
    return np.concatenate([np.asarray(g)[:k] for k, g in out], axis=0)


def _pairs_into(model, s, e, h_p, eps, ds, n_active, n_max, pdi, e_idx, h_idx, combine):
    """Evaluate sorted ``(edge, human)`` pairs chunk by chunk and write their edges' PDI."""
    n = len(e_idx)
    c = chunk_size(n)
    lo, calls = 0, []
    while lo < n:
        hi = min(lo + c, n)
        if hi < n:  # move the cut back to the first pair of the edge it would split
            hi = max(int(np.searchsorted(e_idx, e_idx[hi], side="left")), lo + 1)
        ei, hi_idx = e_idx[lo:hi], h_idx[lo:hi]
        k = hi - lo
        first = np.r_[True, ei[1:] != ei[:-1]]
        ps = np.zeros((c, 2), s.dtype)
        pe = np.zeros((c, 2), s.dtype)
        ph = np.zeros((c, 3), s.dtype)
        ci = np.full(c, c - 1, np.int32)  # padding pairs: masked, on the last slot
        valid = np.zeros(c, bool)
        ps[:k], pe[:k], ph[:k] = s[ei], e[ei], h_p[hi_idx]
        ci[:k], valid[:k] = np.cumsum(first) - 1, True
        out = pair_kernel(
            model, ps, pe, ph, ci, valid, eps, ds, n_active, combine=combine, n_max=n_max
        )  # dispatched asynchronously; read back below
        calls.append((ei[first], out))
        lo = hi
    for edges, out in calls:
        pdi[edges] = np.asarray(out)[: len(edges)]


def _gated_costs(model, s, e, h_p, m_p, eps, ds, horizon, combine, n_max):
    """Eager two-pass evaluation: gate every pair, then evaluate only the gated pairs.

    Pairs are cut into fixed-size chunks that never split an edge's pairs, so the per-edge
    union stays inside one kernel call. Returns NumPy ``(cost, pdi)`` of shape ``(E,)``.
    """
    poly = np.asarray(_region_polygon_jit(model, horizon)).astype(s.dtype)
    poly = _compact_polygon(poly)
    gate = _gate_chunks(poly, s, e, h_p, m_p)
    e_idx, h_idx = np.nonzero(gate)  # sorted by edge
    pdi = np.zeros(s.shape[0], s.dtype)
    n_active = np.asarray(max(int(m_p.sum()), 1), s.dtype)
    run = (model, s, e, h_p, eps, ds, n_active, n_max, pdi)
    if combine == "union" and len(e_idx):
        # An edge gated by one human only has union = that human's PDI exactly: those (the
        # majority) take the cheap summing kernel, the rest the log-domain union.
        starts_ = np.r_[True, e_idx[1:] != e_idx[:-1]]
        count = np.diff(np.r_[np.flatnonzero(starts_), len(e_idx)])
        single = np.repeat(count == 1, count)
        _pairs_into(*run, e_idx[single], h_idx[single], "sum")
        _pairs_into(*run, e_idx[~single], h_idx[~single], "union")
    else:
        _pairs_into(*run, e_idx, h_idx, combine)
    length = np.sqrt(np.sum((e - s) ** 2, axis=1, dtype=s.dtype))
    return length * (1 + pdi), pdi


def _dense_chunks(model, s, e, h_p, m_p, scalars, combine, n_max):
    """The dense kernel over fixed-size edge chunks (NumPy ``(cost, pdi)``)."""
    out = [
        (k, edge_costs_kernel(model, sc, ec, h_p, m_p, *scalars, combine=combine, n_max=n_max))
        for k, sc, ec in _edge_chunks(s, e)
    ]
    cost = np.concatenate([np.asarray(r[0])[:k] for k, r in out])
    pdi = np.concatenate([np.asarray(r[1])[:k] for k, r in out])
    return cost, pdi


def _float_dtype(x):
    dt = getattr(x, "dtype", None)
    if dt is not None and jnp.issubdtype(dt, jnp.floating):
        return np.dtype(dt)
    return np.dtype(jnp.result_type(float))


def _is_sharded(x) -> bool:
    return isinstance(x, jax.Array) and len(x.sharding.device_set) > 1


def edge_costs(
    model,
    starts,
    ends,
    humans,
    *,
    eps=DEFAULT_EPS,
    ds=DEFAULT_DS,
    combine: str = "union",
    horizon=DEFAULT_HORIZON,
    human_mask=None,
    n_max: int = DEFAULT_N_MAX,
    pad: bool | None = None,
    gated: bool = True,
):
    """Danger-aware costs of world-frame straight segments (SPEC §5, §7).

    ``cost = |b - a| (1 + PDI)`` (paper eq. cost_func) with the segment's PDI against every
    human whose future region it meets; a segment that meets no region costs its length.

    Combination over humans (per sample point for SM/GMR, SPEC §5 choice):

    - ``"union"`` (default): the probability of being near any of them,
      ``1 - prod_h (1 - DI_h)``, summed over the sample points. For GMM the union of the
      eps-box probabilities ``(2 eps)^2 f_h`` is integrated along the segment (closed-form sum
      minus a quadrature of the overlap correction).
    - ``"sum"``: ``sum_h PDI_h``.   - ``"mean"``: ``sum_h PDI_h / H_active``.

    Args:
      model: ``StochasticModel``, ``GMR``, ``MixtureGMR`` or ``GMM``.
      starts, ends: ``(..., 2)`` world segment end points (same shape).
      humans: ``(H, 3)`` human poses ``(x, y, theta)``.
      eps: vicinity half-width [m] (> 0).
      ds: sample spacing [m] (> 0).
      combine: ``"union"``, ``"sum"`` or ``"mean"``.
      horizon: future-region horizon ``T_R`` [s] (> 0).
      human_mask: ``(H,)`` bool, which humans count (padding / out of sensor range).
      n_max: static cap on the sample points per segment.
      pad: pad ``E`` and ``H`` to power-of-two buckets (default: when the inputs are concrete and
        not sharded). Sharded inputs (along the edge axis) keep their sharding.
      gated: on the padded (eager) path, first gate every pair against the regions, then
        evaluate the SM/GMR danger of the gated pairs only (typically a fifth of them): the
        same numbers as the dense kernel at a fraction of the work. Under ``jit``/``grad`` and
        for sharded inputs the dense kernel runs.

    Returns:
      ``(cost (...), pdi (...))``.
    """
    check_option("combine", combine, COMBINE)
    check_last_dim("starts", starts, 2)
    check_last_dim("ends", ends, 2)
    if np.shape(starts) != np.shape(ends):
        raise ValueError(
            f"starts and ends must have the same shape, got {np.shape(starts)} and {np.shape(ends)}"
        )
    humans_shape = np.shape(humans)
    if len(humans_shape) != 2 or humans_shape[1] != 3:
        raise ValueError(f"humans must have shape (H, 3), got {tuple(humans_shape)}")
    check_finite("starts", starts)
    check_finite("ends", ends)
    check_finite("humans", humans)
    check_positive("eps", eps)
    check_positive("ds", ds)
    check_positive("horizon", horizon)
    if human_mask is not None and np.shape(human_mask) != (humans_shape[0],):
        raise ValueError(
            f"human_mask must have shape ({humans_shape[0]},), got {np.shape(human_mask)}"
        )

    dtype = _float_dtype(starts)
    h = humans_shape[0]
    batch_shape = tuple(np.shape(starts)[:-1])
    concrete = all(is_concrete(x) for x in (starts, ends, humans, human_mask))
    if pad is None:
        pad = concrete and not (_is_sharded(starts) or _is_sharded(ends))
    model = jax.tree.map(lambda x: jnp.asarray(x, dtype), model)
    scalars = tuple(jnp.asarray(x, dtype) for x in (eps, ds, horizon))
    if pad:
        # Host-side chunking into fixed shapes (humans padded to a power-of-two bucket): no
        # eager XLA op sees the raw sizes, so a caller whose batch size changes every step
        # compiles each kernel once.
        s = np.asarray(starts, dtype).reshape(-1, 2)
        en = np.asarray(ends, dtype).reshape(-1, 2)
        h_pad = bucket_size(h, minimum=16)  # one human bucket covers a typical sensor range
        h_p = np.zeros((h_pad, 3), dtype)
        m_p = np.zeros((h_pad,), bool)
        h_p[:h] = np.asarray(humans, dtype)
        m_p[:h] = True if human_mask is None else np.asarray(human_mask, bool)
        if gated:
            cost, pdi = _gated_costs(model, s, en, h_p, m_p, *scalars, combine, n_max)
        else:
            cost, pdi = _dense_chunks(model, s, en, h_p, m_p, scalars, combine, n_max)
        cost = cost.reshape(batch_shape)
        pdi = pdi.reshape(batch_shape)
        # device_put, not jnp.asarray: the latter compiles a staging op for every new shape
        return jax.device_put(cost), jax.device_put(pdi)
    starts = jnp.asarray(starts, dtype).reshape(-1, 2)
    ends = jnp.asarray(ends, dtype).reshape(-1, 2)
    humans = jnp.asarray(humans, dtype)
    mask = jnp.ones((h,), bool) if human_mask is None else jnp.asarray(human_mask, bool)
    cost, pdi = edge_costs_kernel(
        model, starts, ends, humans, mask, *scalars, combine=combine, n_max=n_max
    )
    return cost.reshape(batch_shape), pdi.reshape(batch_shape)
