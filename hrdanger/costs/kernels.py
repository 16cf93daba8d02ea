"""The pure jitted kernels of the edge costs (method §5, §7); the host side is ``schedule``.

- :data:`dense_kernel`: every (segment, human) pair at once, gated by the region: what runs
  under ``jit``/``grad`` and for sharded inputs.
- :func:`gate_kernel`: pass 1 of the eager path, which humans' regions each edge meets.
- :data:`group_kernel`: pass 2, the path danger of edges grouped by how many regions they meet.
- :data:`direct_kernel`: both passes in one kernel, for small calls.

All are free of Python side effects and dtype-generic; none validates its inputs (the public
:func:`hrdanger.edge_costs` does).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from hrdanger.danger import (
    SUM_PIECE,
    pdi_gmm_line,
    pdi_points_sum,
    pdi_union_rows,
    point_danger,
    sample_count,
    sample_points,
    union_probability,
)
from hrdanger.models import is_line_gmm
from hrdanger.numerics import safe_norm
from hrdanger.regions import region_polygon, segment_hits_polygon_xy

#: The rules that combine the dangers of several humans; the first is the default (method §5).
COMBINE = ("union", "sum", "mean")


def _frames_xy(starts, ends, humans):
    """Segment end points in the humans' frames as separate ``(...)`` coordinate arrays.

    ``starts, ends (..., 2)`` and ``humans (..., 3)`` broadcast; nothing is stacked on a
    trailing axis of size 2, which keeps the hot loops vectorised.
    """
    c, s = jnp.cos(humans[..., 2]), jnp.sin(humans[..., 2])
    ax, ay = starts[..., 0] - humans[..., 0], starts[..., 1] - humans[..., 1]
    bx, by = ends[..., 0] - humans[..., 0], ends[..., 1] - humans[..., 1]
    return c * ax + s * ay, -s * ax + c * ay, c * bx + s * by, -s * bx + c * by


def _trapezoid_weights(mask, n):
    """Trapezoid weights over ``t in [0, 1]`` for the first ``n`` of ``mask``'s points."""
    idx = jnp.arange(mask.shape[-1])
    step = 1.0 / jnp.maximum(n - 1.0, 1.0)
    end = (idx == 0) | (idx == (n - 1.0)[..., None])
    w = jnp.where(end, 0.5, 1.0) * step[..., None]
    return jnp.where(mask & (n[..., None] > 1), w, 0.0)


#: The dense kernel takes its humans one by one (:func:`hrdanger.danger.pdi_union_rows`)
#: when there are fewer than this (a float32 vector's lanes on AVX-512), else on a trailing
#: axis of the batch.
UNION_ROWS_BELOW = 16


def _dense_kernel(model, starts, ends, humans, human_mask, eps, ds, horizon, combine, n_max):
    """Unchecked kernel: ``starts, ends (E, 2)``, ``humans (H, 3)``, ``human_mask (H,)``."""
    dtype = starts.dtype
    poly = region_polygon(model, horizon).astype(dtype)
    a_ln, a_lt, b_ln, b_lt = _frames_xy(starts[:, None, :], ends[:, None, :], humans[None])
    gate = segment_hits_polygon_xy(a_ln, a_lt, b_ln, b_lt, poly) & human_mask[None, :]  # (E, H)
    length = safe_norm(ends - starts)
    n_active = jnp.maximum(jnp.sum(human_mask), 1).astype(dtype)

    if is_line_gmm(model):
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
        if combine == "union" and humans.shape[0] < UNION_ROWS_BELOW:
            rows = [(a_ln[:, h], a_lt[:, h], b_ln[:, h], b_lt[:, h]) for h in range(gate.shape[1])]
            pdi = pdi_union_rows(model, rows, eps, ds, n_max)
        elif combine == "union":
            pdi = pdi_points_sum(model, a_ln, a_lt, b_ln, b_lt, eps, ds, n_max, combine_axis=1)
        else:
            pdi = jnp.sum(pdi_points_sum(model, a_ln, a_lt, b_ln, b_lt, eps, ds, n_max), axis=1)
            if combine == "mean":
                pdi = pdi / n_active
    return length * (1.0 + pdi), pdi


dense_kernel = jax.jit(_dense_kernel, static_argnames=("combine", "n_max"))


def n_words(h_pad: int) -> int:
    return (h_pad + 31) // 32


@functools.partial(jax.jit, static_argnames=("n_max",))
def gate_kernel(poly, rows, humans, n_humans, ds, n_max):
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
    n_word = n_words(humans.shape[0])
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
        tuple(jnp.zeros(shape, jnp.uint32) for _ in range(n_word)),
    )
    count, words = jax.lax.fori_loop(0, n_humans, row, init)
    dx, dy = e_t[0] - s_t[0], e_t[1] - s_t[1]
    length = jnp.sqrt(dx * dx + dy * dy)
    n = sample_count(length, ds, n_max).astype(jnp.int32)
    return count * (n_max + 1) + n, jnp.stack(words), length


def _next_slot(words: tuple):
    """The lowest set bit of each column of the bit words ``(C,)`` each: ``((h, on), words)``,
    ``h (C,)`` its human index (0 where no bit is left), ``on (C,)`` whether there was one, and
    the words with that bit cleared."""
    words = list(words)
    h = jnp.zeros(words[0].shape, jnp.int32)
    found = jnp.zeros(words[0].shape, bool)
    for w, x in enumerate(words):
        take = (x != 0) & ~found
        low = x & (~x + jnp.uint32(1))  # lowest set bit
        idx = 31 - jax.lax.clz(low).astype(jnp.int32)
        h = jnp.where(take, 32 * w + idx, h)
        words[w] = jnp.where(take, x & (x - jnp.uint32(1)), x)
        found = found | take
    return (h, found), tuple(words)


def _slots(bits, k: int):
    """The first ``k`` set bits of each column of ``bits (W, C)``: ``k`` pairs ``(h, on)`` of
    ``(C,)`` human indices (0 where the slot is empty) and masks."""
    words = tuple(bits[w] for w in range(bits.shape[0]))
    slots = []
    for _ in range(k):
        slot, words = _next_slot(words)
        slots.append(slot)
    return slots


#: Human slots unrolled in the group kernel (edges meeting 1, 2, 3-4 or 5-8 regions); more take
#: the looped one, whose carries of ``(slots, C)`` samples cost about 2.7x an unrolled slot's
#: sample. A bucket of 8 took a captured Hotel tick's 5-8-region edges from 5.4 to 3.0 ms of
#: kernel time; a bucket of 3 or 6 as well cost more calls than it saved (docs/engine.md).
UNROLLED_K = (1, 2, 4, 8)


def _group_kernel(model, rows, bits, humans, eps, n_hi, k_hi, k, combine, slots=None):
    """Path danger of a chunk of edges against up to ``k`` gated humans each.

    Args:
      rows: ``(5, C)`` the edges' world-frame start ``x, y``, end ``x, y`` and sample count
        ``N``, or ``(6, C)`` with a sixth row ``i0``: the column evaluates the samples ``i0,
        i0 + 1, ...`` of its edge (a piece of a long edge, ``schedule.PIECE_SLOTS``).
      bits: ``(W, C)`` which humans each edge meets (``gate_kernel``); every edge of the chunk
        meets at most ``k`` (static) of them.
      humans: ``(H, 4)`` human ``x, y, cos(theta), sin(theta)``.
      n_hi: the largest number of samples of a column of the chunk (traced): the sample loop
        runs that many slots, so chunks of short edges do not pay for the longest one.
      k_hi: the largest count of the chunk (traced), used when ``k`` is past ``UNROLLED_K``.
      combine: ``"union"`` or ``"sum"`` over the edge's humans.
      slots: with ``rows (6, C)`` and ``k`` past ``UNROLLED_K`` (static; not for the GMM line
        integral): every column has at most this many samples, and the looped kernel runs its
        loop over the human slots with all ``(slots, C)`` samples at once
        (:func:`_humans_outer`).

    Returns:
      ``(C,)`` PDI. Up to ``max(UNROLLED_K)`` humans, the human slots are separate ``(C,)``
      arrays and the union a static product over them, so everything stays elementwise on the
      edge axis (a ``(k, C)`` layout with row slices, or a segment sum per sample, both ran
      several times slower on the CPU). Past that, an inner loop runs over ``k_hi`` slots of
      stacked ``(k, C)`` frames: the same arithmetic, with a compile time that does not grow
      with ``k``.
    """
    dtype = rows.dtype
    s_t, e_t, n = rows[0:2], rows[2:4], rows[4]
    i0 = rows[5] if rows.shape[0] > 5 else None

    def frame_of(h, on):
        pose = humans[h]  # (C, 4)
        c, s = pose[:, 2], pose[:, 3]
        ax, ay = s_t[0] - pose[:, 0], s_t[1] - pose[:, 1]
        bx, by = e_t[0] - pose[:, 0], e_t[1] - pose[:, 1]
        a_ln, a_lt = c * ax + s * ay, -s * ax + c * ay
        # b - a in the human frame, as the dense kernel forms it (the same rounding)
        return a_ln, a_lt, c * bx + s * by - a_ln, -s * bx + c * by - a_lt, on

    looped = k > max(UNROLLED_K)
    if looped and slots is not None:
        return _humans_outer(model, s_t, e_t, n, i0, bits, frame_of, eps, k_hi, combine, slots)
    if looped:
        # The first k_hi slots only, one at a time (the bits taken as _slots takes them):
        # building all k = the human bucket's slots cost 1.6 us an edge at 64 people, whatever
        # the chunk's counts (5-14 in the UCY plaza's crowd), more than its samples did
        def build(j, carry):
            words, stacked = carry
            (h, on), words = _next_slot(words)
            stacked = tuple(x.at[j].set(f) for x, f in zip(stacked, frame_of(h, on)))
            return words, stacked

        width = n.shape[0]
        empty = tuple(jnp.zeros((k, width), dtype) for _ in range(4))
        empty += (jnp.zeros((k, width), bool),)
        words0 = tuple(bits[w] for w in range(bits.shape[0]))
        _, stacked = jax.lax.fori_loop(0, k_hi, build, (words0, empty))  # 5 arrays (k, C)

        def each_frame(fn, init):
            """``fn(carry, frame)`` over the chunk's first ``k_hi`` human slots."""
            row = lambda j: tuple(x[j] for x in stacked)  # noqa: E731
            return jax.lax.fori_loop(0, k_hi, lambda j, c: fn(c, row(j)), init)
    else:
        frames = [frame_of(h, on) for h, on in _slots(bits, k)]

        def each_frame(fn, init):
            for frame in frames:
                init = fn(init, frame)
            return init

    step = 1.0 / jnp.maximum(n - 1.0, 1.0)
    area = (2.0 * eps) ** 2
    zero = jnp.zeros(n.shape, dtype)

    line_pdi = is_line_gmm(model)
    if line_pdi:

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
        i = i if i0 is None else i0 + i  # the sample's index on its edge (exact in floats)
        t = i * step
        live = i < n

        def point(carry, frame):  # carry: (sum p, union p, prod (1 - p)) at this sample
            a_ln, a_lt, d_ln, d_lt, on = frame
            q_ln, q_lt = a_ln + t * d_ln, a_lt + t * d_lt
            if line_pdi:  # eps-box probabilities along the segment (dense kernel's GMM union)
                p = jnp.minimum(area * model.pdf(jnp.stack([q_ln, q_lt], -1)), 1.0)
            else:
                p = point_danger(model, q_ln, q_lt, eps)
            p = jnp.where(on & live, p, 0.0)
            total, union, survive = carry
            # the union as sum_h p_h prod_{h' < h} (1 - p_h'): non-negative terms, exact for one
            return total + p, union + p * survive, survive * (1.0 - p)

        total, union, _ = each_frame(point, (zero, zero, zero + 1.0))
        if not line_pdi:
            return acc + (union if combine == "union" else total)
        # minus the trapezoid quadrature of the overlap correction sum_h p_h - union(p)
        w = jnp.where((i == 0) | (i == n - 1), 0.5, 1.0) * step * length / area
        w = jnp.where(live & (n > 1), w, 0.0)
        return acc - w * (total - union)

    if line_pdi:

        def body(j, acc):  # two slots per iteration: fewer loop trips, the same masks
            return slot(2 * j + 1.0, slot(2.0 * j, acc))

        out = jax.lax.fori_loop(0, (n_hi + 1) // 2, body, total)
        return jnp.maximum(out, 0.0)

    # the sum in pieces of SUM_PIECE samples (the dense kernel's order); a column that is a
    # piece of a long edge (rows with i0) has one
    def piece_sum(p, acc):
        lo = p * SUM_PIECE
        trips = jnp.minimum((n_hi - lo + 1) // 2, SUM_PIECE // 2)
        first = lo.astype(dtype)

        def body(j, part):  # two slots per iteration: fewer loop trips, the same masks
            return slot(first + 2 * j + 1.0, slot(first + 2.0 * j, part))

        return acc + jax.lax.fori_loop(0, trips, body, zero)

    return jax.lax.fori_loop(0, (n_hi + SUM_PIECE - 1) // SUM_PIECE, piece_sum, zero)


def _humans_outer(model, s_t, e_t, n, i0, bits, frame_of, eps, k_hi, combine, slots: int):
    """The looped group kernel for columns of at most ``slots`` samples: a loop over the
    chunk's first ``k_hi`` human slots (each taken from the bits as :func:`_slots` takes them),
    each trip evaluating that human's danger at all ``(slots, C)`` samples at once and folding
    it into the running sum, union and survival of every sample. The sample-outer form takes
    one trip per sample and human, each over a ``(C,)`` row of stacked frames: 2.5x the
    unrolled kernel's cost per sample on a 2,048-edge chunk, most of it trips.

    The same arithmetic and order as the sample-outer form: per sample, humans in bit order;
    per column, samples added in index order."""
    dtype = s_t.dtype
    step = 1.0 / jnp.maximum(n - 1.0, 1.0)
    i = i0 + jnp.arange(slots, dtype=dtype)[:, None]  # (S, C) sample indices on the edge
    t = i * step
    live = i < n
    zero = jnp.zeros(t.shape, dtype)

    def human(_, carry):
        words, total, union, survive = carry
        (h, on), words = _next_slot(words)
        a_ln, a_lt, d_ln, d_lt, on = frame_of(h, on)
        p = point_danger(model, a_ln + t * d_ln, a_lt + t * d_lt, eps)
        p = jnp.where(on & live, p, 0.0)
        return words, total + p, union + p * survive, survive * (1.0 - p)

    words = tuple(bits[w] for w in range(bits.shape[0]))
    _, total, union, _ = jax.lax.fori_loop(0, k_hi, human, (words, zero, zero, zero + 1.0))
    per_sample = union if combine == "union" else total
    out = jnp.zeros(n.shape, dtype)
    for j in range(slots):
        out = out + per_sample[j]
    return out


group_kernel = jax.jit(_group_kernel, static_argnames=("k", "combine", "slots"))


def _direct_kernel(poly, model, rows, humans, n_humans, eps, ds, n_max, combine):
    """Both passes in one kernel, for small calls (``schedule.DIRECT_CHUNKS``): the gate,
    then the group kernel over every human slot (looped to the largest count). A replanner
    adding one node costs a few dozen edges, where the two-pass path's host round trip
    between the kernels costs more than the kernels (1.0 against about 0.2 ms).

    Returns ``(length (C,), pdi (C,))``; the same arithmetic as the two-pass path.
    """
    key, bits, length = gate_kernel(poly, rows, humans, n_humans, ds, n_max=n_max)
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


@jax.jit
def human_table(poses):
    """``(H, 3)`` poses to ``(H, 4)`` ``x, y, cos(theta), sin(theta)``, with XLA's ``cos`` and
    ``sin``: the dense kernel's, so both paths see the same frames to the last bit."""
    return jnp.concatenate([poses[:, :2], jnp.cos(poses[:, 2:3]), jnp.sin(poses[:, 2:3])], 1)
