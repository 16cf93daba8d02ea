"""World-frame edge costs in bulk (SPEC §5, §7): ``cost = |b - a| (1 + PDI)``.

One call costs ``E`` segments against ``H`` humans: each segment is moved into each human's
frame, gated by that human's future region, and the per-human dangers are combined by one of
three named rules. Eager (concrete) calls gate every pair first and evaluate only the gated
ones, in fixed-size chunks, so a planner whose edge count changes every step compiles a
bounded set of kernels (all of them up front with :func:`warm_up`); under ``jit``/``grad`` and
for sharded inputs one dense kernel runs. The design and its measurements: ``docs/engine.md``.
"""

from __future__ import annotations

import concurrent.futures
import functools

import jax
import jax.numpy as jnp
import numpy as np

from hrdanger.danger import (
    DEFAULT_DS,
    DEFAULT_EPS,
    DEFAULT_N_MAX,
    pdi_gmm_line,
    pdi_points_sum,
    point_danger,
    sample_count,
    sample_points,
)
from hrdanger.models import model_kind
from hrdanger.numerics import safe_norm
from hrdanger.regions import DEFAULT_HORIZON, region_polygon, segment_hits_polygon_xy
from hrdanger.validation import (
    check_finite,
    check_last_dim,
    check_option,
    check_positive,
    is_concrete,
)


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
    kind = model_kind(model)
    dtype = starts.dtype
    poly = region_polygon(model, horizon).astype(dtype)
    a_ln, a_lt, b_ln, b_lt = _frames_xy(starts[:, None, :], ends[:, None, :], humans[None])
    gate = segment_hits_polygon_xy(a_ln, a_lt, b_ln, b_lt, poly) & human_mask[None, :]  # (E, H)
    length = safe_norm(ends - starts)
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


# ---------------------------------------------------------------------------------------------
# Eager two-pass path: gate every pair, then evaluate the gated pairs grouped by edge.
# ---------------------------------------------------------------------------------------------
GATE_CHUNKS = (65536, 8192, 1024)  # edges per gate-kernel call, largest first
GROUP_CHUNKS = (16384, 2048, 256)  # edge-human slots per group-kernel call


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
    return tuple(head) + best


def _padded(x, lo, hi, size):
    """``x[..., lo:hi]`` zero-padded along the last axis to ``size``."""
    out = np.zeros(x.shape[:-1] + (size,), x.dtype)
    out[..., : hi - lo] = x[..., lo:hi]
    return out


def _n_words(h_pad: int) -> int:
    return (h_pad + 31) // 32


@functools.partial(jax.jit, static_argnames=("n_max",))
def _gate_kernel(poly, rows, humans, n_humans, ds, n_max):
    """Gate and group keys of a chunk of edges.

    Args:
      poly: ``(M, 2)`` region polygon (human frame); ``rows (4, C)`` edge start and end points;
        ``humans (H, 4)`` ``x, y, cos(theta), sin(theta)``, of which the first ``n_humans``
        (traced) count; ``ds`` sample spacing.

    Returns:
      ``key (C,)`` int32 ``count (n_max + 1) + N``: ``count`` the number of regions the edge
      meets and ``N`` its sample count (eq. PDI_lin_sto_model, from the world-frame length);
      ``bits (W, C)`` uint32, bit ``h`` of word ``h // 32`` set when the edge meets human
      ``h``'s region; ``length (C,)`` the world-frame length.
    """
    n_words = _n_words(humans.shape[0])
    s_t, e_t = rows[0:2], rows[2:4]
    shape = s_t.shape[1:]

    def row(i, carry):
        # one human's row per trip, elementwise over the edges; the loop runs over the humans
        # present only, so the padding of the human bucket costs nothing
        count, words = carry
        x, y, c, s = humans[i, 0], humans[i, 1], humans[i, 2], humans[i, 3]
        ax, ay = s_t[0] - x, s_t[1] - y
        bx, by = e_t[0] - x, e_t[1] - y
        hit = segment_hits_polygon_xy(
            c * ax + s * ay, -s * ax + c * ay, c * bx + s * by, -s * bx + c * by, poly
        )
        bit = hit.astype(jnp.uint32) << (i % 32).astype(jnp.uint32)
        words = tuple(jnp.where(i // 32 == w, wd | bit, wd) for w, wd in enumerate(words))
        return count + hit, words

    init = (
        jnp.zeros(shape, jnp.int32),
        tuple(jnp.zeros(shape, jnp.uint32) for _ in range(n_words)),
    )
    count, words = jax.lax.fori_loop(0, n_humans, row, init)
    dx, dy = e_t[0] - s_t[0], e_t[1] - s_t[1]
    length = jnp.sqrt(dx * dx + dy * dy)
    n = sample_count(length, ds, n_max).astype(jnp.int32)
    return count * (n_max + 1) + n, jnp.stack(words), length


def _slots(bits, k: int):
    """The first ``k`` set bits of each column of ``bits (W, C)``: ``k`` pairs ``(h, on)`` of
    ``(C,)`` human indices (0 where the slot is empty) and masks."""
    words = [bits[w] for w in range(bits.shape[0])]
    slots = []
    for _ in range(k):
        h = jnp.zeros(words[0].shape, jnp.int32)
        found = jnp.zeros(words[0].shape, bool)
        for w, x in enumerate(words):
            take = (x != 0) & ~found
            low = x & (~x + jnp.uint32(1))  # lowest set bit
            idx = 31 - jax.lax.clz(low).astype(jnp.int32)
            h = jnp.where(take, 32 * w + idx, h)
            words[w] = jnp.where(take, x & (x - jnp.uint32(1)), x)
            found = found | take
        slots.append((h, found))
    return slots


UNROLLED_K = (1, 2, 4)  # human slots unrolled in the group kernel; more take the looped one


def _group_kernel(model, rows, bits, humans, eps, n_hi, k_hi, k, combine):
    """Path danger of a chunk of edges against up to ``k`` gated humans each.

    Args:
      rows: ``(5, C)`` the edges' world-frame start ``x, y``, end ``x, y`` and sample count.
      bits: ``(W, C)`` which humans each edge meets (``_gate_kernel``); every edge of the chunk
        meets at most ``k`` (static) of them.
      humans: ``(H, 4)`` human ``x, y, cos(theta), sin(theta)``.
      n_hi: the largest ``N`` of the chunk (traced): the sample loop runs that many slots, so
        chunks of short edges do not pay for the longest one.
      k_hi: the largest count of the chunk (traced), used when ``k`` is past ``UNROLLED_K``.
      combine: ``"union"`` or ``"sum"`` over the edge's humans.

    Returns:
      ``(C,)`` PDI. Up to ``max(UNROLLED_K)`` humans, the human slots are separate ``(C,)``
      arrays and the union a static product over them, so everything stays elementwise on the
      edge axis (a ``(k, C)`` layout with row slices, or a segment sum per sample, both ran
      several times slower on the CPU). Past that, an inner loop runs over ``k_hi`` slots of
      stacked ``(k, C)`` frames: the same arithmetic, with a compile time that does not grow
      with ``k``.
    """
    kind = model_kind(model)
    dtype = rows.dtype
    s_t, e_t, n = rows[0:2], rows[2:4], rows[4]
    frames = []
    for h, on in _slots(bits, k):
        pose = humans[h]  # (C, 4)
        c, s = pose[:, 2], pose[:, 3]
        ax, ay = s_t[0] - pose[:, 0], s_t[1] - pose[:, 1]
        bx, by = e_t[0] - pose[:, 0], e_t[1] - pose[:, 1]
        a_ln, a_lt = c * ax + s * ay, -s * ax + c * ay
        # b - a in the human frame, as the dense kernel forms it (the same rounding)
        frames.append((a_ln, a_lt, c * bx + s * by - a_ln, -s * bx + c * by - a_lt, on))
    looped = k > max(UNROLLED_K)
    if looped:
        stacked = tuple(jnp.stack(x) for x in zip(*frames))  # 5 arrays (k, C)

        def each_frame(fn, init):
            """``fn(carry, frame)`` over the chunk's first ``k_hi`` human slots."""
            row = lambda j: tuple(x[j] for x in stacked)  # noqa: E731
            return jax.lax.fori_loop(0, k_hi, lambda j, c: fn(c, row(j)), init)
    else:

        def each_frame(fn, init):
            for frame in frames:
                init = fn(init, frame)
            return init

    step = 1.0 / jnp.maximum(n - 1.0, 1.0)
    area = (2.0 * eps) ** 2
    zero = jnp.zeros(n.shape, dtype)

    if kind == "gmm":

        def line(total, frame):  # closed-form line integral (eq. PDI_GMM)
            a_ln, a_lt, d_ln, d_lt, on = frame
            a = jnp.stack([a_ln, a_lt], -1)
            b = jnp.stack([a_ln + d_ln, a_lt + d_lt], -1)
            return total + jnp.where(on, pdi_gmm_line(model, a, b), 0.0)

        total = each_frame(line, zero)
        if combine != "union" or k == 1:
            return total
        dx, dy = e_t[0] - s_t[0], e_t[1] - s_t[1]
        length = jnp.sqrt(dx * dx + dy * dy)

    def slot(i, acc):
        t = i * step
        live = i < n

        def point(carry, frame):  # carry: (sum p, union p, prod (1 - p)) at this sample
            a_ln, a_lt, d_ln, d_lt, on = frame
            q_ln, q_lt = a_ln + t * d_ln, a_lt + t * d_lt
            if kind == "gmm":  # eps-box probabilities along the segment (see _kernel's GMM union)
                p = jnp.minimum(area * model.pdf(jnp.stack([q_ln, q_lt], -1)), 1.0)
            else:
                p = point_danger(model, q_ln, q_lt, eps)
            p = jnp.where(on & live, p, 0.0)
            total, union, survive = carry
            # the union as sum_h p_h prod_{h' < h} (1 - p_h'): non-negative terms, exact for one
            return total + p, union + p * survive, survive * (1.0 - p)

        total, union, _ = each_frame(point, (zero, zero, zero + 1.0))
        if kind != "gmm":
            return acc + (union if combine == "union" else total)
        # minus the trapezoid quadrature of the overlap correction sum_h p_h - union(p)
        w = jnp.where((i == 0) | (i == n - 1), 0.5, 1.0) * step * length / area
        w = jnp.where(live & (n > 1), w, 0.0)
        return acc - w * (total - union)

    def body(j, acc):  # two slots per iteration: fewer loop trips, the same masks
        return slot(2 * j + 1.0, slot(2.0 * j, acc))

    out = jax.lax.fori_loop(0, (n_hi + 1) // 2, body, total if kind == "gmm" else zero)
    return jnp.maximum(out, 0.0) if kind == "gmm" else out


group_kernel = jax.jit(_group_kernel, static_argnames=("k", "combine"))


DIRECT_CHUNKS = (128,)  # edges per call of the one-pass kernel for small calls


def _direct_kernel(poly, model, rows, humans, n_humans, eps, ds, n_max, combine):
    """Both passes in one kernel, for calls of at most ``DIRECT_CHUNKS[0]`` edges: the gate,
    then the group kernel over every human slot (looped to the largest count). A replanner
    adding one node costs a few dozen edges, where the two-pass path's host round trip
    between the kernels costs more than the kernels (1.0 against about 0.2 ms).

    Returns ``(length (C,), pdi (C,))``; the same arithmetic as the two-pass path.
    """
    key, bits, length = _gate_kernel(poly, rows, humans, n_humans, ds, n_max=n_max)
    n = key % (n_max + 1)
    count = key // (n_max + 1)
    rows5 = jnp.concatenate([rows, n[None].astype(rows.dtype)], axis=0)
    pdi = _group_kernel(
        model,
        rows5,
        bits,
        humans,
        eps,
        jnp.max(n),
        jnp.max(count),
        k=humans.shape[0],
        combine=combine,
    )
    return length, pdi


direct_kernel = jax.jit(_direct_kernel, static_argnames=("n_max", "combine"))


def _slot_bucket(count: int, h_pad: int) -> int:
    """Human slots of the group kernel for edges meeting ``count`` regions."""
    return next((k for k in UNROLLED_K if count <= k), h_pad)


_region_polygon_jit = jax.jit(region_polygon)
_POLYGONS: dict = {}


def _kernel_combine(combine: str) -> str:
    """The group kernels' combination: ``"mean"`` is a ``"sum"`` divided on the host."""
    return "union" if combine == "union" else "sum"


def _by_value(cache: dict, tag, tree, make):
    """``make()`` cached in ``cache`` under ``tag`` and the values of ``tree``'s (NumPy)
    leaves; the cache is emptied past 64 entries."""
    leaves, treedef = jax.tree.flatten(tree)
    key = (tag, treedef) + tuple(
        (np.asarray(x).dtype.str, np.shape(x), np.asarray(x).tobytes()) for x in leaves
    )
    out = cache.get(key)
    if out is None:
        if len(cache) > 64:
            cache.clear()
        out = cache[key] = make()
    return out


def _gate_polygon(model, horizon, dtype) -> np.ndarray:
    """The compacted region polygon of ``model`` at ``horizon``, cached by value: a replanner
    asks for the same one thousands of times, and computing it costs a device round trip."""

    def make():
        return _compact_polygon(np.asarray(_region_polygon_jit(model, horizon)).astype(dtype))

    return _by_value(_POLYGONS, (np.dtype(dtype).str, float(horizon)), model, make)


def _compact_polygon(poly: np.ndarray) -> np.ndarray:
    """Drop repeated vertices of a padded polygon, then pad to a power-of-two vertex count."""
    keep = np.r_[True, np.any(poly[1:] != poly[:-1], axis=1)]
    if keep.sum() > 1 and np.all(poly[0] == poly[-1]):
        keep[-1] = False
    v = poly[keep]
    m = bucket_size(len(v), minimum=4)
    return np.concatenate([v, np.repeat(v[-1:], m - len(v), axis=0)])


def _shared_args(model, h_p, eps, ds):
    """The arguments every kernel call of one ``edge_costs`` call shares, on the device once
    (passing them from the host would transfer them again for each call): the model, humans
    as ``(H, 4)`` ``x, y, cos(theta), sin(theta)``, ``eps`` and ``ds``."""
    model, eps, ds = _on_device((model, eps, ds))
    return model, _human_table(h_p), eps, ds


_ON_DEVICE: dict = {}


def _on_device(tree):
    """``jax.device_put(tree)``, cached by value: ``device_put`` costs about 0.2 ms a leaf in
    Python, more than a small ``edge_costs`` call's kernels, and a replanner passes the same
    model and scalars every time."""
    return _by_value(_ON_DEVICE, None, tree, lambda: jax.device_put(tree))


@jax.jit
def _human_table(poses):
    """``(H, 3)`` poses to ``(H, 4)`` ``x, y, cos(theta), sin(theta)``, with XLA's ``cos`` and
    ``sin``: the dense kernel's, so both paths see the same frames to the last bit."""
    return jnp.concatenate([poses[:, :2], jnp.cos(poses[:, 2:3]), jnp.sin(poses[:, 2:3])], 1)


def _gated_start(model, s, e, h_p, m_p, eps, ds, horizon, combine, n_max):
    """Eager two-pass evaluation: gate every pair, then evaluate only the gated pairs.

    1. ``_gate_kernel`` over fixed-size edge chunks returns per edge its length, which humans'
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
    poly = _gate_polygon(model, horizon, dtype)
    n_edges = s.shape[0]
    # the counted humans first: the gate loops over them only, and bit h names row h of h_p
    n_humans = int(m_p.sum())
    h_p = np.concatenate([h_p[m_p], h_p[~m_p]])
    shared = _shared_args(model, h_p, eps, ds)
    # one (5, E + 1) table: start, end, N; column E is a zero dummy that pads every chunk
    table = np.zeros((5, n_edges + 1), dtype)
    table[0:2, :n_edges], table[2:4, :n_edges] = s.T, e.T
    bits = np.zeros((_n_words(h_p.shape[0]), n_edges + 1), np.uint32)
    length = np.empty(n_edges, dtype)
    model_d, humans, eps_d, ds_ = shared
    kernel_combine = _kernel_combine(combine)
    if n_edges <= DIRECT_CHUNKS[0]:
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

        return finish_direct
    gates = [
        (
            lo,
            hi,
            _gate_kernel(
                poly, _padded(table[0:4], lo, hi, c), humans, np.int32(n_humans), ds_, n_max=n_max
            ),
        )
        for lo, hi, c in _chunks(n_edges, GATE_CHUNKS)
    ]
    calls, keys, first = [], [], 0
    for lo, hi, (k_c, b_c, l_c) in gates:
        keys.append(np.asarray(k_c)[: hi - lo])  # waits for this gate chunk only
        bits[:, lo:hi] = np.asarray(b_c)[:, : hi - lo]
        length[lo:hi] = np.asarray(l_c)[: hi - lo]
        if hi - first >= GATE_CHUNKS[0] or hi == n_edges:
            # Group whole large gate chunks on their own (the device evaluates one while the
            # host sorts the next); smaller calls are grouped at once, so that their group
            # chunks stay full (each kernel call has a fixed cost).
            key = np.concatenate(keys)
            calls += _dispatch_groups(shared, table, bits, first, key, n_max, combine)
            keys, first = [], hi

    def finish():
        pdi = np.zeros(n_edges + 1, dtype)
        for where, out in calls:
            pdi[where] = np.asarray(out)
        pdi = pdi[:n_edges]  # (the dummy column took every padding slot's zero)
        if combine == "mean":
            pdi /= np.asarray(max(n_humans, 1), dtype)
        return length * (1 + pdi), pdi

    return finish


def _dispatch_groups(shared, table, bits, lo, key, n_max, combine):
    """Sort, group and dispatch the gated edges ``lo .. lo + len(key)`` of ``table``; returns
    ``(table columns (C,), pending PDI (C,))`` per group-kernel call."""
    model, humans, eps, _ = shared
    n_edges = table.shape[1] - 1
    # a mixture's slot costs K Gaussians: padding is worth fewer slots than for the SM
    slack = CHUNK_SLACK if model_kind(model) == "sm" else CHUNK_SLACK // 8
    n = key % (n_max + 1)
    table[4, lo : lo + len(key)] = n
    h_pad = humans.shape[0]
    # int16 keys take NumPy's radix sort (several times faster than its int32 merge sort)
    small = (h_pad + 1) * (n_max + 1) < 2**15
    order = np.argsort(key.astype(np.int16 if small else np.int32), kind="stable")
    count = key[order] // (n_max + 1)
    cuts = [0] + [c for c in UNROLLED_K if c < h_pad] + [h_pad]
    bounds = np.searchsorted(count, np.array(cuts) + 0.5)  # edges by slot bucket
    plan, pieces, offset = [], [], 0  # (k, offset, size, n_hi, k_hi) per chunk
    for j in range(len(cuts) - 1):
        idx, cnt = order[bounds[j] : bounds[j + 1]], count[bounds[j] : bounds[j + 1]]
        if not len(idx):
            continue
        k = _slot_bucket(int(cnt[0]), h_pad)
        for a, b, c in _chunks(len(idx), GROUP_CHUNKS, per=k, slack=slack):
            piece = np.full(c, n_edges, np.int64)  # padded with the dummy column
            piece[: b - a] = idx[a:b] + lo
            pieces.append(piece)
            plan.append((k, offset, c, n[idx[a:b]].max(), cnt[b - 1]))
            offset += c
    if not plan:
        return []
    where = np.concatenate(pieces)
    rows, rbits = table[:, where], bits[:, where]
    kernel_combine = _kernel_combine(combine)
    return [
        (
            where[o : o + c],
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
            ),
        )
        for k, o, c, n_hi, k_hi in plan
    ]


def warm_up(
    model,
    n_humans: int = 1,
    *,
    dtype=None,
    combine: str = "union",
    horizon=DEFAULT_HORIZON,
    n_max: int = DEFAULT_N_MAX,
) -> int:
    """Compile every kernel that eager :func:`edge_costs` calls with this configuration use.

    Which kernels a call runs depends on its data (how many edges, how many humans' regions
    each edge meets), so a replanner would otherwise compile a new variant in the middle of a
    run the first time, say, an edge meets five regions. After ``warm_up`` nothing compiles
    until the human bucket (``n_humans`` rounded up to a power of two, at least 16), the dtype,
    ``combine``, ``n_max`` or the model's structure changes. Takes a few seconds.

    Args:
      model: the model that will be passed (only its type, structure and dtype matter).
      n_humans: how many humans the calls will pass (its bucket is what matters).
      dtype: float dtype of the calls' segments (default: JAX's default float).
      combine, horizon, n_max: as for :func:`edge_costs`.

    Returns:
      The number of kernel variants run (each compiles once per process).
    """
    check_option("combine", combine, COMBINE)
    check_positive("horizon", horizon)
    dtype = np.dtype(jnp.zeros((), dtype).dtype)
    model_kind(model)
    model = jax.tree.map(lambda x: np.asarray(x, dtype), model)  # as edge_costs passes them
    eps, ds, horizon = (np.asarray(x, dtype) for x in (DEFAULT_EPS, DEFAULT_DS, horizon))
    h_pad = bucket_size(n_humans, minimum=16)
    poly = _gate_polygon(model, horizon, dtype)
    shared = _shared_args(model, np.zeros((h_pad, 3), dtype), eps, ds)
    model, humans, eps, ds = shared
    kernel_combine = _kernel_combine(combine)
    calls = []  # the same argument types as _gated_start passes
    for c in GATE_CHUNKS:
        rows = np.zeros((4, c), dtype)
        calls.append(
            functools.partial(_gate_kernel, poly, rows, humans, np.int32(1), ds, n_max=n_max)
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
        for size in GROUP_CHUNKS:
            c = max(size // k, 1)
            rows = np.zeros((5, c), dtype)
            bits = np.zeros((_n_words(h_pad), c), np.uint32)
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
                )
            )
    # XLA compiles outside the GIL: two threads compile two variants at a time
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(lambda call: call(), calls))
    jax.block_until_ready(runs)
    return len(runs)


def _dense_chunks(model, s, e, h_p, m_p, scalars, combine, n_max):
    """The dense kernel over fixed-size edge chunks (NumPy ``(cost, pdi)``)."""
    out = [
        (
            hi - lo,
            edge_costs_kernel(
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
    _defer: bool = False,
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
      host: on the padded path, return NumPy arrays instead of JAX arrays (the results are
        assembled on the host; moving them to the device costs two transfers, which a caller
        that reads them on the host, like a planner, does not need).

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
    leaves = (starts, ends, humans, human_mask, eps, ds, horizon, *jax.tree.leaves(model))
    concrete = all(is_concrete(x) for x in leaves)
    if pad is None:
        pad = concrete and not (_is_sharded(starts) or _is_sharded(ends))
    if pad:
        if not concrete:
            raise ValueError("pad=True needs concrete inputs (not traced by jit, vmap or grad)")
        # host (NumPy) leaves: converting them with jnp costs a dispatch each, every call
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
            finish = _gated_start(model, s, en, h_p, m_p, *scalars, combine, n_max)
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

        return result if _defer else result()
    if _defer:
        raise ValueError("edge_costs_start needs concrete, unsharded inputs (the padded path)")
    starts = jnp.asarray(starts, dtype).reshape(-1, 2)
    ends = jnp.asarray(ends, dtype).reshape(-1, 2)
    humans = jnp.asarray(humans, dtype)
    mask = jnp.ones((h,), bool) if human_mask is None else jnp.asarray(human_mask, bool)
    cost, pdi = edge_costs_kernel(
        model, starts, ends, humans, mask, *scalars, combine=combine, n_max=n_max
    )
    return cost.reshape(batch_shape), pdi.reshape(batch_shape)


def edge_costs_start(model, starts, ends, humans, **kwargs):
    """:func:`edge_costs` without waiting: the kernels are dispatched, and the returned
    function waits for them and returns NumPy ``(cost, pdi)``.

    JAX runs the kernels on its own threads, so a caller (a planner checking pedestrian
    collisions, say) can do other work before it calls the function. The inputs must be
    concrete and unsharded (the padded path); the keywords are those of :func:`edge_costs`.
    """
    return edge_costs(model, starts, ends, humans, **kwargs, _defer=True)
