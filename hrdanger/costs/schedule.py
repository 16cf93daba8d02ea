"""The host side of the edge costs: validation, chunk plans, sort, gather, dispatch, warm-up.

Eager (concrete) calls gate every (edge, human) pair first and evaluate only the gated ones, in
fixed-size chunks, so a planner whose edge count changes every step compiles a bounded set of
kernels (all of them up front with :func:`warm_up`); under ``jit``/``grad`` and for sharded
inputs the dense kernel runs. The kernels are in :mod:`hrdanger.costs.kernels`; what repeated
calls share is in the caller's :class:`~hrdanger.costs.cache.EdgeCostCache`.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from hrdanger.costs.cache import EdgeCostCache
from hrdanger.costs.kernels import (
    COMBINE,
    UNROLLED_K,
    dense_kernel,
    direct_kernel,
    gate_kernel,
    group_kernel,
    human_table,
    n_words,
)
from hrdanger.danger import DEFAULT_DS, DEFAULT_EPS, DEFAULT_N_MAX, SUM_PIECE
from hrdanger.models import is_line_gmm, model_kind
from hrdanger.numerics import bucket_size
from hrdanger.regions import DEFAULT_HORIZON
from hrdanger.validation import (
    check_finite,
    check_last_dim,
    check_option,
    check_positive,
    is_concrete,
)

GATE_CHUNKS = (65536, 8192, 1024)  # edges per gate-kernel call, largest first
GROUP_CHUNKS = (16384, 2048, 256)  # edge-human slots per group-kernel call


#: Sample slots per column of the group kernel: an edge with more sample points is evaluated
#: in pieces of this many consecutive points, one column each, and its pieces' sums are added
#: on the host in order (the order every kernel sums in, :data:`hrdanger.danger.SUM_PIECE`).
#: A chunk's sample loop runs to its largest count, so without pieces one long edge makes
#: every column of its chunk pay for its samples (on a Hotel tick, whose edges have 2-35
#: points, the chunks evaluated 3.5x the pairs' samples).
PIECE_SLOTS = SUM_PIECE

CHUNK_SLACK = 2048  # padding (edges, or edge-human slots) worth saving a kernel call


def _chunks(n: int, sizes=GATE_CHUNKS, per: int = 1, slack: int = CHUNK_SLACK):
    """``(lo, hi, size)`` cuts of ``n`` items into fixed-size chunks of ``sizes[i] / per`` items.

    The cut minimises the number of kernel calls plus the padding in units of ``slack`` slots
    (``per`` slots per item): every call has a fixed cost (dispatch, transfers: about 0.1 ms)
    worth about ``CHUNK_SLACK`` padded SM slots, fewer for the mixtures, whose slots cost K
    times more. Every call runs one of the same few compiled
    shapes, so a caller whose sizes change every step (a replanner) compiles each kernel once
    per size."""
    plan = _chunk_plan(
        n, tuple(sorted({max(c // per, 1) for c in sizes})), per * CHUNK_SLACK / slack
    )
    lo = 0
    for size in plan:
        yield lo, min(lo + size, n), size
        lo += size


def _chunk_plan(n: int, sizes: tuple, per: float) -> tuple:
    """The chunk sizes of :func:`_chunks` for ``n`` items (``sizes`` ascending), largest first:
    full chunks of the largest size while more than two of them remain, then the cheapest
    combination of counts for the rest (a small enumeration: the counts of all but the
    smallest size, the smallest covering what is left)."""
    head = []
    while n > 2 * sizes[-1]:
        head.append(sizes[-1])
        n -= sizes[-1]
    return tuple(head) + _chunk_tail(n, sizes, per)


@functools.lru_cache(maxsize=4096)
def _chunk_tail(n: int, sizes: tuple, per: float) -> tuple:
    """The cheapest chunk sizes for the last ``n`` items of :func:`_chunk_plan` (at most two
    of the largest size's worth): remembered, as a replanner asks for the same few often."""
    desc = sizes[::-1]
    best, best_cost = (), float("inf")

    def search(i, rest, counts):
        nonlocal best, best_cost
        if i == len(desc) - 1:
            counts = counts + [-(-max(rest, 0) // desc[i])]
            total = sum(k * c for k, c in zip(counts, desc))
            cost = sum(counts) + (total - n) * per / CHUNK_SLACK
            if cost < best_cost:
                best_cost = cost
                best = tuple(c for k, c in zip(counts, desc) for _ in range(k))
            return
        for k in range(-(-max(rest, 0) // desc[i]) + 1):
            search(i + 1, rest - k * desc[i], counts + [k])

    if n > 0:
        search(0, n, [])
    return best


def _padded(x, lo, hi, size):
    """``x[..., lo:hi]`` zero-padded along the last axis to ``size``."""
    out = np.zeros(x.shape[:-1] + (size,), x.dtype)
    out[..., : hi - lo] = x[..., lo:hi]
    return out


#: Edges per call of the one-pass kernel, which takes every call of up to the largest: the
#: two-pass path's host round trip between its kernels costs more than evaluating every human
#: slot of a few hundred edges. Calls of 200-512 edges of a Hotel replay tick (9 people, the
#: growth's new edges) took 0.73-0.76 ms one-pass against 1.09-1.44 ms two-pass, 768 edges
#: 1.69 against 1.28 ms (the same values, development machine, 512-bit vectors).
DIRECT_CHUNKS = (128, 256, 512)


def _slot_bucket(count: int, h_pad: int) -> int:
    """Human slots of the group kernel for edges meeting ``count`` regions."""
    return next((k for k in UNROLLED_K if count <= k), h_pad)


#: The slots per edge that size a looped group kernel's chunks (``GROUP_CHUNKS / LOOPED_PER``
#: edges), whatever its bucket: its inner loop runs over the chunk's largest count ``k_hi``,
#: not over the bucket's ``k`` slots, and the counts past ``max(UNROLLED_K)`` met in a crowd
#: are mostly 9-14 (the UCY plaza's 47 people: every count from 5 to 14). Sized by ``k`` (64
#: for that crowd), its chunks held 256 edges, and one tick made 46 calls of them. With eight
#: slots unrolled, 16 slots an edge (chunks of 1,024 edges) read no different from 8 on 20-60
#: people, one run faster and one slower.
LOOPED_PER = 8


def _chunk_per(k: int) -> int:
    """Slots per edge by which the group kernel with ``k`` slots sizes its chunks."""
    return k if k <= max(UNROLLED_K) else LOOPED_PER


def _group_sizes(k: int) -> tuple:
    """Edges per call of the group kernel with ``k`` slots, largest first."""
    return tuple(max(size // _chunk_per(k), 1) for size in GROUP_CHUNKS)


def _group_slots(model, k: int, n_max: int):
    """The group kernel's static ``slots`` for bucket ``k``: the piece size for the looped
    kernel (not for the GMM line integral, whose edges are one piece), else ``None``."""
    if k <= max(UNROLLED_K) or is_line_gmm(model):
        return None
    return min(PIECE_SLOTS, n_max)


def _kernel_combine(combine: str) -> str:
    """The group kernels' combination: ``"mean"`` is a ``"sum"`` divided on the host."""
    return "union" if combine == "union" else "sum"


def _shared_args(cache: EdgeCostCache, model, h_p, eps, ds):
    """The arguments every kernel call of one ``edge_costs`` call shares, on the device once
    (passing them from the host would transfer them again for each call): the model, humans
    as ``(H, 4)`` ``x, y, cos(theta), sin(theta)``, ``eps`` and ``ds``. The model and scalars
    come from ``cache`` (a replanner passes the same ones every time); the humans move."""
    model, eps, ds = cache.on_device((model, eps, ds))
    return model, human_table(h_p), eps, ds


def _gated_start(cache, model, s, e, h_p, m_p, eps, ds, horizon, combine, n_max):
    """Eager two-pass evaluation: gate every pair, then evaluate only the gated pairs.

    1. ``gate_kernel`` over fixed-size edge chunks returns per edge its length, which humans'
       regions it meets (a bit set) and a key ``(count, N)``: the number of those humans and
       the sample count.
    2. The gated edges are sorted by key (a radix sort on the host), cut into groups of at
       most ``k`` humans (``UNROLLED_K``, then all) and fixed-size chunks of ``C / k`` edges,
       gathered once, and dispatched to ``group_kernel``, whose sample loop runs to each
       chunk's largest ``N`` only.

    JAX runs the kernels asynchronously: for large calls the host sorts and gathers one large
    gate chunk while the device evaluates the previous one. Returns, once the group kernels
    are dispatched, a function that waits for them and returns NumPy ``(cost, pdi)`` of shape
    ``(E,)``.
    """
    dtype = s.dtype
    poly = cache.polygon(model, horizon, dtype)
    n_edges = s.shape[0]
    # the counted humans first: the gate loops over them only, and bit h names row h of h_p
    n_humans = int(m_p.sum())
    h_p = np.concatenate([h_p[m_p], h_p[~m_p]])
    shared = _shared_args(cache, model, h_p, eps, ds)
    # one (5, E + 1) table: start, end, N; column E is a zero dummy that pads every chunk
    table = np.zeros((5, n_edges + 1), dtype)
    table[0:2, :n_edges], table[2:4, :n_edges] = s.T, e.T
    bits = np.zeros((n_words(h_p.shape[0]), n_edges + 1), np.uint32)
    length = np.empty(n_edges, dtype)
    model_d, humans, eps_d, ds_ = shared
    kernel_combine = _kernel_combine(combine)
    if n_edges <= DIRECT_CHUNKS[-1]:
        calls = [
            (
                lo,
                hi,
                direct_kernel(
                    poly,
                    model_d,
                    _padded(table[0:4], lo, hi, c),
                    humans,
                    np.int32(n_humans),
                    eps_d,
                    ds_,
                    n_max=n_max,
                    combine=kernel_combine,
                ),
            )
            for lo, hi, c in _chunks(n_edges, DIRECT_CHUNKS)
        ]

        def finish_direct():
            pdi = np.empty(n_edges, dtype)
            for lo, hi, (l_c, p_c) in calls:
                length[lo:hi] = np.asarray(l_c)[: hi - lo]
                pdi[lo:hi] = np.asarray(p_c)[: hi - lo]
            if combine == "mean":
                pdi /= np.asarray(max(n_humans, 1), dtype)
            return length * (1 + pdi), pdi

        return PendingCosts(finish_direct)
    gates = [
        (
            lo,
            hi,
            gate_kernel(
                poly, _padded(table[0:4], lo, hi, c), humans, np.int32(n_humans), ds_, n_max=n_max
            ),
        )
        for lo, hi, c in _chunks(n_edges, GATE_CHUNKS)
    ]
    calls = []

    def dispatch():
        keys, first, held = [], 0, None
        for lo, hi, (k_c, b_c, l_c) in gates:
            keys.append(np.asarray(k_c)[: hi - lo])  # waits for this gate chunk only
            bits[:, lo:hi] = np.asarray(b_c)[:, : hi - lo]
            length[lo:hi] = np.asarray(l_c)[: hi - lo]
            if hi - first >= GATE_CHUNKS[0] or hi == n_edges:
                # Group whole large gate chunks on their own (the device evaluates one while
                # the host sorts the next), dispatching only full largest chunks and holding
                # the rest of each bucket for the next (each kernel call has a fixed cost: on
                # 200,000 edges x 5 humans, grouping every gate chunk whole made 32 calls, 12
                # of them partial); smaller calls are grouped at once.
                key = np.concatenate(keys)
                more, held = _dispatch_groups(
                    shared, table, bits, first, key, n_max, combine, held, final=hi == n_edges
                )
                calls.extend(more)
                keys, first = [], hi

    def finish():
        # an edge's pieces' sums, added in order in the kernels' dtype (SUM_PIECE)
        parts = np.zeros((-(-n_max // _piece_size(model, n_max)), n_edges + 1), dtype)
        for where, part, out in calls:
            parts[part, where] = np.asarray(out)
        pdi = parts[0]
        for more in parts[1:]:
            pdi = pdi + more
        pdi = pdi[:n_edges]  # (the dummy column took every padding slot's zero)
        if combine == "mean":
            pdi /= np.asarray(max(n_humans, 1), dtype)
        return length * (1 + pdi), pdi

    return PendingCosts(finish, dispatch)


class PendingCosts:
    """An engine call that :func:`edge_costs_start` dispatched: calling it waits for the
    kernels and returns NumPy ``(cost, pdi)``.

    A call of more than ``DIRECT_CHUNKS[-1]`` edges runs in two passes with the host between
    them: the gate pass is dispatched at once, and the evaluation pass can be dispatched only
    once the host has the gate's keys (it sorts and gathers the gated edges by them). The call
    does that when it is waited for, unless :meth:`advance` did it before: a caller with two
    pieces of host work can run one while the gate pass runs, call :meth:`advance`, and run
    the other while the evaluation pass runs.
    """

    __slots__ = ("_finish", "_dispatch")

    def __init__(self, finish: Callable[[], tuple], dispatch: Callable[[], None] | None = None):
        self._finish = finish
        self._dispatch = dispatch

    def advance(self) -> None:
        """Wait for the gate pass and dispatch the evaluation pass, without waiting for it
        (nothing for a one-pass call, or once done)."""
        dispatch, self._dispatch = self._dispatch, None
        if dispatch is not None:
            dispatch()

    def __call__(self) -> tuple:
        self.advance()
        return self._finish()


def _piece_size(model, n_max: int) -> int:
    """Samples per piece: :data:`PIECE_SLOTS`, or the whole edge for the closed-form line
    integral (its sum is over the whole edge)."""
    return n_max if is_line_gmm(model) else min(PIECE_SLOTS, n_max)


def _pieces(n: np.ndarray, count: np.ndarray, piece: int):
    """The pieces of the gated edges (``count > 0``) of sample counts ``n``: per piece its
    edge (an index into ``n``), its first sample ``i0`` and its number of samples."""
    gated = np.flatnonzero(count > 0)
    if not gated.size or n[gated].max() <= piece:  # every gated edge is one piece
        return gated, np.zeros(gated.size, n.dtype), n[gated]
    per = -(-n[gated] // piece)
    edge = np.repeat(gated, per)
    first = np.cumsum(per) - per
    i0 = (np.arange(edge.size) - np.repeat(first, per)) * piece
    return edge, i0, np.minimum(n[edge] - i0, piece)


@functools.lru_cache(maxsize=64)
def _bucket_of(h_pad: int) -> np.ndarray:
    """``(h_pad + 1,)``: the slot bucket (:func:`_slot_bucket`) of every region count."""
    return np.array([_slot_bucket(c, h_pad) for c in range(h_pad + 1)], np.int64)


def _piece_keys(count: np.ndarray, m: np.ndarray, piece: int, h_pad: int) -> np.ndarray:
    """Sort keys ``(P,)`` of pieces meeting ``count`` regions with ``m`` samples each: by slot
    bucket, then, in an unrolled bucket (whose kernel evaluates all ``k`` slots whatever the
    count), by ``m`` from the longest down, else by count, then ``m``. The key over
    ``piece + 1`` is the bucket's ``k`` or the count.

    Why the longest first: a chunk's sample loop runs to its longest piece, and in a Hotel
    tick's buckets ``m`` spreads over 1-16 with a fifth at 16, so the largest chunks (cut
    first) hold the long pieces they run to anyway and the small ones the short pieces; in
    ascending order the largest chunks ran from ``m = 1`` past the middle. On five captured
    Hotel ticks the chunks evaluated 12 % fewer slot samples than in count order (the same
    values: a column's sum does not depend on its chunk)."""
    bucket = _bucket_of(h_pad)[count]
    unrolled = count <= max(UNROLLED_K)
    return np.where(unrolled, bucket * (piece + 1) + (piece - m), count * (piece + 1) + m)


def _dispatch_groups(shared, table, bits, lo, key, n_max, combine, held=None, final=True):
    """Sort, group and dispatch the gated edges ``lo .. lo + len(key)`` of ``table`` in
    pieces of at most :data:`PIECE_SLOTS` samples, with the pieces ``held`` back by the
    previous call; returns ``(table columns (C,), piece numbers (C,), pending PDI (C,))`` per
    group-kernel call, a column's PDI being its piece's sum, and, unless ``final``, the pieces
    held back (each bucket's beyond its full largest chunks) as ``(edge, i0, samples, key)``
    arrays."""
    model, humans, eps, _ = shared
    n_edges = table.shape[1] - 1
    # a mixture's slot costs K Gaussians: padding is worth fewer slots than for the SM
    slack = CHUNK_SLACK if model_kind(model) == "sm" else CHUNK_SLACK // 8
    n = key % (n_max + 1)
    table[4, lo : lo + len(key)] = n
    piece = _piece_size(model, n_max)
    edge, i0, m = _pieces(n, key // (n_max + 1), piece)
    h_pad = humans.shape[0]
    pkey = _piece_keys(key[edge] // (n_max + 1), m, piece, h_pad)
    edge = edge + lo
    if held is not None:
        edge, i0, m, pkey = (np.concatenate(x) for x in zip(held, (edge, i0, m, pkey)))
    # int16 keys take NumPy's radix sort (several times faster than its int32 merge sort)
    small = (h_pad + 1) * (piece + 1) < 2**15
    order = np.argsort(pkey.astype(np.int16 if small else np.int32), kind="stable")
    count = pkey[order] // (piece + 1)
    cuts = [c for c in UNROLLED_K if c < h_pad] + [h_pad]
    bounds = np.searchsorted(count, np.array(cuts) + 0.5)  # pieces by slot bucket
    plan, cols, offset, b0, keep = [], [], 0, 0, []  # (k, offset, size, n_hi, k_hi) per chunk
    for b1 in bounds:
        idx, cnt = order[b0:b1], count[b0:b1]
        b0 = b1
        if not len(idx):
            continue
        k = _slot_bucket(int(cnt[0]), h_pad)
        if final:
            cuts_k = _chunks(len(idx), GROUP_CHUNKS, per=_chunk_per(k), slack=slack)
        else:  # full largest chunks only; the rest waits for the next gate chunk's pieces
            big = _group_sizes(k)[0]
            full = len(idx) // big * big
            keep.append(idx[full:])
            cuts_k = [(a, a + big, big) for a in range(0, full, big)]
        for a, b, c in cuts_k:
            col = np.full(c, -1, np.int64)  # padded with the dummy column
            col[: b - a] = idx[a:b]
            cols.append(col)
            plan.append((k, offset, c, m[idx[a:b]].max(), cnt[b - 1]))
            offset += c
    rest = np.concatenate(keep) if keep else np.zeros(0, np.int64)
    held = None if final else (edge[rest], i0[rest], m[rest], pkey[rest])
    if not plan:
        return [], held
    col = np.concatenate(cols)
    pad = col < 0
    where = np.where(pad, n_edges, edge[col])
    first = np.where(pad, 0, i0[col])
    rows = np.empty((6, where.size), table.dtype)  # the table's columns and the first sample
    np.take(table, where, axis=1, out=rows[:5])
    rows[5] = first
    rbits = np.take(bits, where, axis=1)  # (advanced indexing of the columns: ~2.7x slower)
    part = first // piece
    kernel_combine = _kernel_combine(combine)
    return [
        (
            where[o : o + c],
            part[o : o + c],
            group_kernel(
                model,
                rows[:, o : o + c],
                rbits[:, o : o + c],
                humans,
                eps,
                np.int32(n_hi),
                np.int32(k_hi),
                k=k,
                combine=kernel_combine,
                slots=_group_slots(model, k, n_max),
            ),
        )
        for k, o, c, n_hi, k_hi in plan
    ], held


def warm_up(
    model,
    n_humans: int = 1,
    *,
    dtype=None,
    combine: str = "union",
    horizon=DEFAULT_HORIZON,
    n_max: int = DEFAULT_N_MAX,
    cache: EdgeCostCache | None = None,
) -> int:
    """Compile every kernel that eager :func:`edge_costs` calls with this configuration use.

    Which kernels a call runs depends on its data (how many edges, how many humans' regions
    each edge meets), so a replanner would otherwise compile a new variant in the middle of a
    run the first time, say, an edge meets five regions. After ``warm_up`` nothing compiles
    until the human bucket (``n_humans`` rounded up to a power of two, at least 16), the dtype,
    ``combine``, ``n_max``, the model's structure or the x64 mode changes. Takes a few seconds.

    The kernels compile in two threads, each under the calling thread's JAX settings: a
    ``with jax.enable_x64(True):`` block around the call reaches them (a new thread starts from
    the global settings, and a kernel compiled there would be compiled again by the first call).

    Args:
      model: the model that will be passed (its type, structure and dtype select the kernels,
        its values the size of the region polygon).
      n_humans: how many humans the calls will pass (its bucket is what matters).
      dtype: float dtype of the calls' segments (default: JAX's default float).
      combine, horizon, n_max: as for :func:`edge_costs`.
      cache: the :class:`~hrdanger.costs.cache.EdgeCostCache` the calls will use; it records
        the configurations it has warmed, so that a caller may call ``warm_up`` before every
        engine call and pay a lookup once its configuration is warm.

    Returns:
      The number of kernel variants run (each compiles once per process); 0 when ``cache`` had
      this configuration warm already.
    """
    check_option("combine", combine, COMBINE)
    check_positive("horizon", horizon)
    model_kind(model)
    # what jnp.zeros((), dtype).dtype gives, without an eager dispatch
    dtype = np.dtype(jax.dtypes.canonicalize_dtype(float if dtype is None else dtype))
    cache = EdgeCostCache() if cache is None else cache
    eps, ds, horizon = (np.asarray(x, dtype) for x in (DEFAULT_EPS, DEFAULT_DS, horizon))
    h_pad = bucket_size(n_humans, minimum=16)
    kernel_combine = _kernel_combine(combine)
    leaves, treedef = jax.tree.flatten(model)
    leaves = [np.asarray(x, dtype) for x in leaves]  # as edge_costs passes them
    config = _warm_config(treedef, leaves, horizon, h_pad, n_max, kernel_combine)
    if cache.is_warm(config):
        return 0
    model = jax.tree.unflatten(treedef, leaves)
    poly = cache.polygon(model, horizon, dtype)
    model, humans, eps, ds = _shared_args(cache, model, np.zeros((h_pad, 3), dtype), eps, ds)
    calls = []  # the same argument types as _gated_start passes
    for c in GATE_CHUNKS:
        rows = np.zeros((4, c), dtype)
        calls.append(
            functools.partial(gate_kernel, poly, rows, humans, np.int32(1), ds, n_max=n_max)
        )
    for c in DIRECT_CHUNKS:
        rows = np.zeros((4, c), dtype)
        calls.append(
            functools.partial(
                direct_kernel,
                poly,
                model,
                rows,
                humans,
                np.int32(1),
                eps,
                ds,
                n_max=n_max,
                combine=kernel_combine,
            )
        )
    for k in sorted({_slot_bucket(count, h_pad) for count in range(1, h_pad + 1)}):
        for c in _group_sizes(k):
            rows = np.zeros((6, c), dtype)
            bits = np.zeros((n_words(h_pad), c), np.uint32)
            calls.append(
                functools.partial(
                    group_kernel,
                    model,
                    rows,
                    bits,
                    humans,
                    eps,
                    np.int32(1),
                    np.int32(1),
                    k=k,
                    combine=kernel_combine,
                    slots=_group_slots(model, k, n_max),
                )
            )
    settings = _thread_settings()

    def run(call):
        with _entered(settings):
            return call()

    # XLA compiles outside the GIL: two threads compile two variants at a time
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(run, calls))
    jax.block_until_ready(runs)
    cache.mark_warm(config)
    return len(runs)


def _warm_config(treedef, leaves, horizon, h_pad: int, n_max: int, kernel_combine: str) -> tuple:
    """The key under which an :class:`EdgeCostCache` records a warmed configuration: the model
    (structure and values of its NumPy leaves: the values shape the gate polygon, whose vertex
    count is a static shape), the horizon, the human bucket, ``n_max``, the kernels'
    combination and the x64 mode. Built without unflattening the model (which validates every
    field), so that a warm lookup costs a few microseconds."""
    return (
        treedef,
        tuple((x.dtype.str, x.shape, x.tobytes()) for x in leaves),
        float(horizon),
        h_pad,
        int(n_max),
        kernel_combine,
        bool(jax.config.jax_enable_x64),
    )


# JAX's settings that a `with jax.enable_x64(...)` (or jax.default_matmul_precision, ...) block
# sets for its own thread only: every one of them, since any may change what a kernel compiles to
_THREAD_LOCAL_SETTINGS = tuple(s for s in vars(jax).values() if isinstance(s, type(jax.enable_x64)))


def _thread_settings() -> list:
    """The calling thread's value of each of JAX's thread-local settings."""
    return [(setting, setting.value) for setting in _THREAD_LOCAL_SETTINGS]


@contextlib.contextmanager
def _entered(settings: list):
    """Sets ``settings`` (from :func:`_thread_settings`) in the thread that enters it."""
    with contextlib.ExitStack() as stack:
        for setting, value in settings:
            stack.enter_context(setting(value))
        yield


def _dense_chunks(model, s, e, h_p, m_p, scalars, combine, n_max):
    """The dense kernel over fixed-size edge chunks (NumPy ``(cost, pdi)``)."""
    out = [
        (
            hi - lo,
            dense_kernel(
                model,
                _padded(s.T, lo, hi, c).T,
                _padded(e.T, lo, hi, c).T,
                h_p,
                m_p,
                *scalars,
                combine=combine,
                n_max=n_max,
            ),
        )
        for lo, hi, c in _chunks(s.shape[0], GROUP_CHUNKS)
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
    host: bool = False,
    cache: EdgeCostCache | None = None,
    _defer: bool = False,
):
    """Danger-aware costs of world-frame straight segments (method §5, §7).

    ``cost = |b - a| (1 + PDI)`` (paper eq. cost_func) with the segment's PDI against every
    human whose future region it meets; a segment that meets no region costs its length.

    Combination over humans (per sample point for SM/GMR, method §5 choice):

    - ``"union"`` (default): the probability of being near any of them,
      ``1 - prod_h (1 - DI_h)``, summed over the sample points. For a GMM with the paper's
      line integral (``pdi="line"``) the union of the eps-box probabilities ``(2 eps)^2 f_h`` is
      integrated along the segment (closed-form sum minus a quadrature of the overlap
      correction).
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
      host: on the padded path, return NumPy arrays instead of JAX arrays (the results are
        assembled on the host; moving them to the device costs two transfers, which a caller
        that reads them on the host, like a planner, does not need).
      cache: an :class:`~hrdanger.costs.cache.EdgeCostCache` that the caller passes to every
        call with this model (a planner): the gated path then reuses the region polygon and the
        device-side model instead of computing them again (about half a millisecond of host time
        a call; the numbers are the same). ``None``: nothing is kept.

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
    model_leaves = jax.tree.leaves(model)
    leaves = (starts, ends, humans, human_mask, eps, ds, horizon, *model_leaves)
    concrete = all(is_concrete(x) for x in leaves)
    if pad is None:
        pad = concrete and not (_is_sharded(starts) or _is_sharded(ends))
    if pad:
        if not concrete:
            raise ValueError("pad=True needs concrete inputs (not traced by jit, vmap or grad)")
        # host (NumPy) leaves: converting them with jnp costs a dispatch each, every call; a
        # model already so (a caller's converted copy) is kept, as rebuilding it validates
        # every field again (about 50 us a call)
        if not all(isinstance(x, np.ndarray) and x.dtype == dtype for x in model_leaves):
            model = jax.tree.map(lambda x: np.asarray(x, dtype), model)
        scalars = tuple(np.asarray(x, dtype) for x in (eps, ds, horizon))
    else:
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
            cache = EdgeCostCache() if cache is None else cache
            finish = _gated_start(cache, model, s, en, h_p, m_p, *scalars, combine, n_max)
        else:
            dense = _dense_chunks(model, s, en, h_p, m_p, scalars, combine, n_max)
            finish = lambda: dense  # noqa: E731

        def result():
            cost, pdi = finish()
            cost, pdi = cost.reshape(batch_shape), pdi.reshape(batch_shape)
            if host or _defer:
                return cost, pdi
            # device_put, not jnp.asarray: the latter compiles a staging op for every new shape
            return jax.device_put(cost), jax.device_put(pdi)

        if not _defer:
            return result()
        return PendingCosts(result, getattr(finish, "advance", None))
    if _defer:
        raise ValueError("edge_costs_start needs concrete, unsharded inputs (the padded path)")
    starts = jnp.asarray(starts, dtype).reshape(-1, 2)
    ends = jnp.asarray(ends, dtype).reshape(-1, 2)
    humans = jnp.asarray(humans, dtype)
    mask = jnp.ones((h,), bool) if human_mask is None else jnp.asarray(human_mask, bool)
    cost, pdi = dense_kernel(
        model, starts, ends, humans, mask, *scalars, combine=combine, n_max=n_max
    )
    return cost.reshape(batch_shape), pdi.reshape(batch_shape)


def edge_costs_start(model, starts, ends, humans, **kwargs) -> PendingCosts:
    """:func:`edge_costs` without waiting: the kernels are dispatched, and the returned
    :class:`PendingCosts` waits for them when called and returns NumPy ``(cost, pdi)``.

    JAX runs the kernels on its own threads, so a caller (a planner checking pedestrian
    collisions, say) can do other work before it calls it; ``.advance()`` between two pieces
    of such work dispatches the second pass of a large call early (:class:`PendingCosts`).
    The inputs must be concrete and unsharded (the padded path); the keywords are those of
    :func:`edge_costs` (a planner passes its ``cache``).
    """
    return edge_costs(model, starts, ends, humans, **kwargs, _defer=True)
