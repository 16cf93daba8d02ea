"""World-frame edge costs in bulk (SPEC §5, §7): ``cost = |b - a| (1 + PDI)``.

One call costs ``E`` segments against ``H`` humans: each segment is moved into each human's
frame, gated by that human's future region, and the per-human dangers are combined by one of
three named rules. Eager callers get padded, bucketed shapes (powers of two), so a planner
whose edge count changes every step triggers a bounded number of compilations.
"""

from __future__ import annotations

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
    pdi_gmm_line,
    point_danger,
    sample_points,
)
from hrdanger.frames import to_human_frame
from hrdanger.regions import DEFAULT_HORIZON, region_polygon, segment_hits_polygon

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
    p = jnp.moveaxis(p, axis, 0)
    surv = jnp.cumprod(1.0 - p, axis=0)
    before = jnp.concatenate([jnp.ones_like(surv[:1]), surv[:-1]], axis=0)
    return jnp.sum(p * before, axis=0)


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
    a = to_human_frame(starts[:, None, :], humans[None, :, :])  # (E, H, 2)
    b = to_human_frame(ends[:, None, :], humans[None, :, :])
    gate = segment_hits_polygon(a, b, poly) & human_mask[None, :]  # (E, H)
    length = _safe_norm(ends - starts)
    n_active = jnp.maximum(jnp.sum(human_mask), 1).astype(dtype)

    if kind == "gmm":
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
            pts, mask, _, n = sample_points(a, b, ds, n_max)  # (E, H, N, 2)
            area = (2.0 * eps) ** 2
            p = jnp.minimum(area * model.pdf(pts), 1.0)
            p = jnp.where(gate[..., None] & mask, p, 0.0)
            corr = jnp.sum(p, axis=1) - union_probability(p, axis=1)  # (E, N)
            w = _trapezoid_weights(mask[:, 0], n[:, 0])
            pdi = jnp.maximum(total - length * jnp.sum(w * corr, axis=-1) / area, 0.0)
    else:
        pts, mask, _, _ = sample_points(a, b, ds, n_max)  # (E, H, N, 2)
        di = point_danger(model, pts[..., 0], pts[..., 1], eps)
        di = jnp.where(gate[..., None] & mask, di, 0.0)  # (E, H, N)
        if combine == "union":
            pdi = jnp.sum(union_probability(di, axis=1), axis=-1)
        else:
            pdi = jnp.sum(di, axis=(1, 2))
            if combine == "mean":
                pdi = pdi / n_active
    return length * (1.0 + pdi), pdi


edge_costs_kernel = jax.jit(_kernel, static_argnames=("combine", "n_max"))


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
        # Host-side padding to power-of-two buckets: no eager XLA op sees the raw sizes, so a
        # caller whose batch size changes every step compiles once per bucket only.
        s = np.asarray(starts, dtype).reshape(-1, 2)
        e = s.shape[0]
        e_pad, h_pad = bucket_size(e), bucket_size(h, minimum=4)
        s_p = np.zeros((e_pad, 2), dtype)
        e_p = np.zeros((e_pad, 2), dtype)
        h_p = np.zeros((h_pad, 3), dtype)
        m_p = np.zeros((h_pad,), bool)
        s_p[:e] = s
        e_p[:e] = np.asarray(ends, dtype).reshape(-1, 2)
        h_p[:h] = np.asarray(humans, dtype)
        m_p[:h] = True if human_mask is None else np.asarray(human_mask, bool)
        cost, pdi = edge_costs_kernel(
            model, s_p, e_p, h_p, m_p, *scalars, combine=combine, n_max=n_max
        )
        cost = np.asarray(cost)[:e].reshape(batch_shape)
        pdi = np.asarray(pdi)[:e].reshape(batch_shape)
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
