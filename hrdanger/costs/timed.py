"""World-frame timed path danger of space-time edges in bulk (method §5b; :mod:`hrdanger.timed`).

One call costs ``E`` space-time segments ``(x, y, t)`` against ``H`` people observed at
``t_obs`` under a :class:`~hrdanger.models.TimedStochasticModel`. Two passes, as the untimed
engine (``docs/engine.md``): a gate kernel tests every (edge, person) pair against the timed gate
(:func:`hrdanger.timed.timed_pair_gate`: the box that holds the person's ``n_sigma`` position
boxes over the edge's own time span), the host packs each gated edge's people into ``K`` slots
(``K`` a power of two >= the largest count), and an evaluation kernel sums the union of the
slots' timed indices over the edge's space-time samples. Both run over fixed-size chunks of
edges (and human buckets of a power of two >= 16), so a replanner compiles a bounded set of
kernels, all of them in :meth:`TimedEdgeCost.warm_up`.

:func:`timed_edge_pdi_dense` is the reference: every pair in one jitted call, with or without
the gate; the chunked path equals it (to the last bits with the gate; within ``N Q(n_sigma)``
without).
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from hrdanger.danger import DEFAULT_DS, DEFAULT_EPS, DEFAULT_N_MAX
from hrdanger.models import TimedStochasticModel
from hrdanger.numerics import bucket_size
from hrdanger.regions import DEFAULT_HORIZON
from hrdanger.timed import (
    DEFAULT_V_REF,
    TIMED_GATE_SIGMA,
    spacetime_sample_count,
    timed_pair_gate,
    timed_pdi_sum,
    timed_point_danger,
)
from hrdanger.validation import check_finite, check_last_dim, check_option, check_positive

__all__ = ["TimedEdgeCost", "timed_edge_pdi_dense", "TIMED_COMBINE"]

#: The rules that combine several people's indices at a sample (as the untimed engine's).
TIMED_COMBINE = ("union", "sum", "mean")
#: Edges per kernel call, largest first (the same sizes for the gate and the evaluation).
TIMED_CHUNKS = (8192, 512)
#: Calls of at most this many edges run :func:`_direct_kernel` (one kernel, one chunk).
DIRECT_EDGES = 128
#: Slot counts with their own unrolled evaluation kernel; more people per edge take the looped
#: one over the whole human bucket.
UNROLLED_SLOTS = (1, 2, 4, 8)


def _frames(sx, sy, ex, ey, pose):
    """End points in the frame of ``pose = (x, y, cos, sin)`` (arrays broadcasting)."""
    x, y, c, s = pose
    ax, ay, bx, by = sx - x, sy - y, ex - x, ey - y
    return c * ax + s * ay, -s * ax + c * ay, c * bx + s * by, -s * bx + c * by


def _gate(model, rows, humans, n_humans, eps, horizon, n_sigma):
    """``(Hp, C)`` bool: pair (person ``h``, edge ``i``) passes the timed gate; rows past
    ``n_humans`` are False. ``rows (6, C)``: start ``x, y``, end ``x, y``, ``tau_a, tau_b``."""

    def one(pose, live):
        a_ln, a_lt, b_ln, b_lt = _frames(rows[0], rows[1], rows[2], rows[3], pose)
        hit = timed_pair_gate(
            model, a_ln, a_lt, b_ln, b_lt, rows[4], rows[5], eps, horizon, n_sigma
        )
        return hit & live

    live = jnp.arange(humans.shape[0]) < n_humans
    return jax.vmap(one, in_axes=(0, 0))(humans, live)


def _eval(model, rows, slots, on, humans, eps, ds, v_ref, horizon, n_max, combine, k_live=None):
    """``(C,)`` timed PDI of edges ``rows (6, C)`` against the people in ``slots (K, C)``
    (indices into ``humans (Hp, 4)``, valid where ``on``): per sample, the indices of the
    ``K`` slots combined (``union``: ``sum_k p_k prod_{k' < k} (1 - p_k')``, non-negative
    terms; ``sum``), summed over the samples and rescaled past the cap (:func:`timed_pdi_sum`).
    """
    k = slots.shape[0]
    frames = []
    for j in range(k):
        pose = humans[slots[j]].T  # (4, C)
        a_ln, a_lt, b_ln, b_lt = _frames(rows[0], rows[1], rows[2], rows[3], pose)
        frames.append((a_ln, a_lt, b_ln - a_ln, b_lt - a_lt, on[j]))
    if k > max(UNROLLED_SLOTS):
        # past a few slots an inner loop over stacked (k, C) frames: the same arithmetic,
        # with a compile time that does not grow with k (unrolled, 16 slots took 10 s); it
        # runs over the first k_live slots only (the people present)
        stacked = tuple(jnp.stack(x) for x in zip(*frames))
        k_hi = k if k_live is None else k_live

        def each_frame(fn, init):
            return jax.lax.fori_loop(
                0, k_hi, lambda j, c: fn(c, tuple(x[j] for x in stacked)), init
            )
    else:

        def each_frame(fn, init):
            for frame in frames:
                init = fn(init, frame)
            return init

    dx, dy = rows[2] - rows[0], rows[3] - rows[1]
    sq = dx * dx + dy * dy
    length = jnp.where(sq > 0, jnp.sqrt(jnp.where(sq > 0, sq, 1.0)), 0.0)
    tau_a, d_tau = rows[4], rows[5] - rows[4]
    n_true = spacetime_sample_count(length, d_tau, ds, v_ref)
    n = jnp.clip(n_true, 1.0, float(n_max))
    step = 1.0 / jnp.maximum(n - 1.0, 1.0)
    zero = jnp.zeros(n.shape, rows.dtype)

    def sample(i, acc):
        i = i.astype(rows.dtype)
        s = i * step
        tau = tau_a + s * d_tau
        live = (i < n) & (tau <= horizon)

        def point(carry, frame):
            a_ln, a_lt, d_ln, d_lt, o = frame
            p = timed_point_danger(model, a_ln + s * d_ln, a_lt + s * d_lt, tau, eps)
            p = jnp.where(o & live, p, 0.0)
            total, union, survive = carry
            return total + p, union + p * survive, survive * (1.0 - p)

        total, union, _ = each_frame(point, (zero, zero, zero + 1.0))
        return acc + (union if combine == "union" else total)

    n_hi = jnp.max(n).astype(jnp.int32)
    out = jax.lax.fori_loop(0, n_hi, sample, zero)
    return out * (n_true / n)


_gate_kernel = jax.jit(_gate)
_eval_kernel = jax.jit(_eval, static_argnames=("n_max", "combine"))


@functools.partial(jax.jit, static_argnames=("n_max", "combine"))
def _direct_kernel(model, rows, humans, n_humans, eps, ds, v_ref, horizon, n_sigma, n_max, combine):
    """Both passes in one kernel for small calls (at most :data:`DIRECT_EDGES` edges: a new
    node's few dozen): the gate's hits are the slots' masks over the whole human bucket, looped
    over the people present. One dispatch instead of two and no host round trip between them,
    as the untimed engine's direct kernel."""
    hits = _gate(model, rows, humans, n_humans, eps, horizon, n_sigma)
    hp, c = hits.shape
    slots = jnp.broadcast_to(jnp.arange(hp, dtype=jnp.int32)[:, None], (hp, c))
    return _eval(
        model, rows, slots, hits, humans, eps, ds, v_ref, horizon, n_max, combine, k_live=n_humans
    )


@jax.jit
def _human_table(poses):
    return jnp.concatenate([poses[:, :2], jnp.cos(poses[:, 2:3]), jnp.sin(poses[:, 2:3])], 1)


def _chunk_plan(n: int, sizes=TIMED_CHUNKS) -> list[tuple[int, int, int]]:
    """``(lo, hi, size)`` cuts of ``n`` items: full chunks of the largest size, then the smallest
    size that holds the rest (so every call has one of ``len(sizes)`` shapes)."""
    plan, lo = [], 0
    big = sizes[0]
    while n - lo >= big:
        plan.append((lo, lo + big, big))
        lo += big
    rest = n - lo
    if rest > 0:
        size = min(s for s in sizes if s >= rest)
        plan.append((lo, n, size))
    return plan


def _pad(x: np.ndarray, size: int, axis: int = -1) -> np.ndarray:
    pad = size - x.shape[axis]
    if pad <= 0:
        return x
    widths = [(0, 0)] * x.ndim
    widths[axis] = (0, pad)
    return np.pad(x, widths)


class TimedEdgeCost:
    """Bulk timed path danger of world-frame space-time edges (module docstring).

    Args:
      model: a :class:`~hrdanger.models.TimedStochasticModel`.
      eps: vicinity half-width [m]; ``ds``: sample spacing [m]; ``v_ref``: the sampling's
        reference speed [m/s] (:mod:`hrdanger.timed`).
      horizon: the prediction horizon [s]: samples later than ``horizon`` after the observation
        count 0 (as the untimed region ends at ``v_ln T_R``).
      n_max: static cap on the samples evaluated per edge (past it: coarser, rescaled).
      combine: ``"union"`` (default), ``"sum"`` or ``"mean"`` over the people.
      dtype: float dtype of the kernels (``None``: JAX's default).
      n_sigma: the gate's half-width in standard deviations.
      warm: compile every kernel of a human bucket on its first call (:meth:`warm_up`), so
        that a replanner compiles nothing later (default); ``False``: compile on demand.
      direct_only: every call runs the direct kernel, in pieces of :data:`DIRECT_EDGES`
        edges, and never the gate and the evaluation passes: for a caller whose calls are a
        few segments (a plan's, judged before it is executed), whose warm-up then compiles one
        kernel per human bucket instead of thirteen. Each edge's value is the same as in a
        call of at most :data:`DIRECT_EDGES` edges (the kernel is elementwise over edges).
    """

    def __init__(
        self,
        model: TimedStochasticModel,
        eps: float = DEFAULT_EPS,
        ds: float = DEFAULT_DS,
        v_ref: float = DEFAULT_V_REF,
        horizon: float = DEFAULT_HORIZON,
        n_max: int = DEFAULT_N_MAX,
        combine: str = "union",
        dtype=None,
        n_sigma: float = TIMED_GATE_SIGMA,
        warm: bool = True,
        direct_only: bool = False,
    ):
        if not isinstance(model, TimedStochasticModel):
            raise TypeError(f"model must be a TimedStochasticModel, got {type(model).__name__}")
        for name, v in (("eps", eps), ("ds", ds), ("v_ref", v_ref), ("horizon", horizon)):
            check_positive(name, v)
        check_positive("n_sigma", n_sigma)
        check_option("combine", combine, TIMED_COMBINE)
        if int(n_max) < 2:
            raise ValueError(f"n_max must be >= 2, got {n_max!r}")
        self.dtype = jnp.zeros(()).dtype if dtype is None else jnp.dtype(dtype)
        dt = self.dtype
        self.model = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dt), model)
        self.eps, self.ds, self.v_ref = (jnp.asarray(v, dt) for v in (eps, ds, v_ref))
        self.horizon, self.n_sigma = jnp.asarray(horizon, dt), jnp.asarray(n_sigma, dt)
        self.n_max, self.combine = int(n_max), combine
        self._warm: set[int] = set()
        self.warm = bool(warm)
        self.direct_only = bool(direct_only)

    def _kernel_combine(self) -> str:
        return "union" if self.combine == "union" else "sum"

    # The three kernels with this cost's model and parameters bound: warm_up compiles exactly
    # what start runs because both call these.
    def _direct(self, rows, table, n_humans):
        return _direct_kernel(
            self.model,
            rows,
            table,
            n_humans,
            self.eps,
            self.ds,
            self.v_ref,
            self.horizon,
            self.n_sigma,
            n_max=self.n_max,
            combine=self._kernel_combine(),
        )

    def _gate(self, rows, table, n_humans):
        return _gate_kernel(self.model, rows, table, n_humans, self.eps, self.horizon, self.n_sigma)

    def _eval(self, rows, slots, on, table):
        return _eval_kernel(
            self.model,
            rows,
            slots,
            on,
            table,
            self.eps,
            self.ds,
            self.v_ref,
            self.horizon,
            n_max=self.n_max,
            combine=self._kernel_combine(),
        )

    def warm_up(self, n_humans: int) -> None:
        """Compile every kernel a call with up to ``n_humans`` people can run (each chunk size,
        each slot count of that human bucket); a warm bucket returns at once."""
        hp = bucket_size(max(int(n_humans), 1), 16)
        if hp in self._warm:
            return
        npdt = np.dtype(self.dtype.name)
        humans = _human_table(np.zeros((hp, 3), npdt))
        rows = np.zeros((6, DIRECT_EDGES), npdt)
        self._direct(rows, humans, 1).block_until_ready()
        for size in () if self.direct_only else TIMED_CHUNKS:
            rows = np.zeros((6, size), npdt)
            self._gate(rows, humans, 1)
            for k in UNROLLED_SLOTS + (hp,):
                slots = np.zeros((k, size), np.int32)
                on = np.zeros((k, size), bool)
                self._eval(rows, slots, on, humans).block_until_ready()
        self._warm.add(hp)

    def start(
        self, starts: np.ndarray, ends: np.ndarray, humans: np.ndarray, t_obs: float
    ) -> Callable[[], np.ndarray]:
        """Start the evaluation of ``(E,)`` timed PDIs; returns a function that waits for them.

        Args:
          starts, ends: ``(E, 3)`` world-frame ``(x, y, t)`` end points, ``t`` on the clock of
            ``t_obs`` (``starts[:, 2] <= ends[:, 2]``: an edge leads forward in time).
          humans: ``(H, 3)`` poses ``(x, y, theta)`` observed at ``t_obs``.
        """
        starts = np.asarray(starts, dtype=float).reshape(-1, 3)
        ends = np.asarray(ends, dtype=float).reshape(-1, 3)
        humans = np.asarray(humans, dtype=float).reshape(-1, 3)
        check_finite("starts", starts)
        check_finite("ends", ends)
        check_finite("humans", humans)
        check_finite("t_obs", t_obs)
        e, h = starts.shape[0], humans.shape[0]
        if e == 0 or h == 0:
            return lambda: np.zeros(e)
        if np.any(ends[:, 2] < starts[:, 2]):
            i = int(np.flatnonzero(ends[:, 2] < starts[:, 2])[0])
            raise ValueError(
                f"edges must lead forward in time, got starts[{i}, 2] = {starts[i, 2]} > "
                f"ends[{i}, 2] = {ends[i, 2]}"
            )
        if self.warm:
            self.warm_up(h)
        hp = bucket_size(h, 16)
        npdt = np.dtype(self.dtype.name)
        # times relative to the observation, in float64 on the host: an absolute clock of
        # any size keeps full precision in float32 kernels (the kernels take the NumPy
        # arrays as they are: jnp.asarray would compile a staging op for every new shape, and
        # a device_put each costs more than the jitted call's own transfer)
        rows = np.stack(
            [
                starts[:, 0],
                starts[:, 1],
                ends[:, 0],
                ends[:, 1],
                starts[:, 2] - t_obs,
                ends[:, 2] - t_obs,
            ]
        ).astype(npdt)
        table = _human_table(_pad(humans.T, hp).T.astype(npdt))
        scale = 1.0 / h if self.combine == "mean" else 1.0
        if e <= DIRECT_EDGES or self.direct_only:
            pieces = [
                (lo, hi, self._direct(_pad(rows[:, lo:hi], size), table, h))
                for lo, hi, size in _chunk_plan(e, (DIRECT_EDGES,))
            ]

            def finish_direct() -> np.ndarray:
                out = np.empty(e)
                for lo, hi, pdi in pieces:
                    out[lo:hi] = np.asarray(pdi, dtype=float)[: hi - lo]
                return out * scale

            return finish_direct
        gates = []
        for lo, hi, size in _chunk_plan(e):
            chunk = _pad(rows[:, lo:hi], size)
            gates.append((lo, hi, self._gate(chunk, table, h)))
        hits = np.concatenate([np.asarray(g)[:, : hi - lo] for lo, hi, g in gates], axis=1)
        counts = hits.sum(axis=0)
        gated = np.flatnonzero(counts)
        out = np.zeros(e)
        if gated.size == 0:
            return lambda: out
        k_max = int(counts[gated].max())
        k = min((u for u in UNROLLED_SLOTS if u >= k_max), default=hp)
        sub = hits[:, gated]
        # each edge's gated people first (a stable sort of the negated hits), then empty slots
        slots = np.argsort(~sub, axis=0, kind="stable")[:k].astype(np.int32)
        on = np.arange(k)[:, None] < counts[gated][None, :]
        slots = np.where(on, slots, 0)
        g_rows = rows[:, gated]
        pending = []
        for lo, hi, size in _chunk_plan(gated.size):
            pending.append(
                (
                    lo,
                    hi,
                    self._eval(
                        _pad(g_rows[:, lo:hi], size),
                        _pad(slots[:, lo:hi], size),
                        _pad(on[:, lo:hi], size),
                        table,
                    ),
                )
            )

        def finish() -> np.ndarray:
            vals = np.concatenate([np.asarray(p, dtype=float)[: hi - lo] for lo, hi, p in pending])
            out[gated] = vals * scale
            return out

        return finish

    def __call__(self, starts, ends, humans, t_obs) -> np.ndarray:
        """``(E,)`` timed PDIs (:meth:`start`, waited for)."""
        return self.start(starts, ends, humans, t_obs)()


def timed_edge_pdi_dense(
    model: TimedStochasticModel,
    starts,
    ends,
    humans,
    t_obs,
    eps=DEFAULT_EPS,
    ds=DEFAULT_DS,
    v_ref=DEFAULT_V_REF,
    horizon=DEFAULT_HORIZON,
    n_max: int = DEFAULT_N_MAX,
    combine: str = "union",
    gate: bool = False,
    n_sigma=TIMED_GATE_SIGMA,
):
    """``(E,)`` timed PDI of every (edge, person) pair in one jitted call: the reference of
    :class:`TimedEdgeCost` (``gate=False``: no pair skipped; ``gate=True``: the same gate).

    ``starts, ends (E, 3)`` world ``(x, y, t)``; ``humans (H, 3)``; ``t_obs`` the observation
    time on the edges' clock.
    """
    check_last_dim("starts", starts, 3)
    check_last_dim("ends", ends, 3)
    check_last_dim("humans", humans, 3)
    check_option("combine", combine, TIMED_COMBINE)
    starts, ends, humans = (np.asarray(x, dtype=float) for x in (starts, ends, humans))
    check_finite("starts", starts)
    check_finite("ends", ends)
    check_finite("humans", humans)
    pdi = _dense(
        model,
        jnp.asarray(starts[:, :2]),
        jnp.asarray(ends[:, :2]),
        jnp.asarray(starts[:, 2] - t_obs),
        jnp.asarray(ends[:, 2] - t_obs),
        jnp.asarray(humans),
        eps,
        ds,
        v_ref,
        horizon,
        n_sigma,
        n_max=int(n_max),
        union=combine == "union",
        gate=bool(gate),
    )
    return pdi / humans.shape[0] if combine == "mean" else pdi


@functools.partial(jax.jit, static_argnames=("n_max", "union", "gate"))
def _dense(model, a, b, tau_a, tau_b, humans, eps, ds, v_ref, horizon, n_sigma, n_max, union, gate):
    pose = (
        humans[None, :, 0],
        humans[None, :, 1],
        jnp.cos(humans[None, :, 2]),
        jnp.sin(humans[None, :, 2]),
    )
    a_ln, a_lt, b_ln, b_lt = _frames(
        a[:, None, 0], a[:, None, 1], b[:, None, 0], b[:, None, 1], pose
    )
    ta = jnp.broadcast_to(tau_a[:, None], a_ln.shape)
    tb = jnp.broadcast_to(tau_b[:, None], a_ln.shape)
    if gate:
        hit = timed_pair_gate(model, a_ln, a_lt, b_ln, b_lt, ta, tb, eps, horizon, n_sigma)
        # a gated-out pair is moved before the observation, where the index is exactly 0,
        # keeping its duration (so its sample count and rescaling are unchanged)
        ta, tb = jnp.where(hit, ta, -1.0 - (tb - ta)), jnp.where(hit, tb, -1.0)
    if union:
        return timed_pdi_sum(
            model, a_ln, a_lt, b_ln, b_lt, ta, tb, eps, ds, v_ref, horizon, n_max, combine_axis=1
        )
    return jnp.sum(
        timed_pdi_sum(model, a_ln, a_lt, b_ln, b_lt, ta, tb, eps, ds, v_ref, horizon, n_max), 1
    )
