"""Small numerical helpers that several engine modules share.

Each exists once here, so that a guard (a zero gradient at a singular point, say) cannot differ
between the modules that use it.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["LOG_2PI", "bucket_size", "even_batch", "inv_det_2x2", "safe_log", "safe_norm"]

#: ``log(2 pi)``, the normalising constant of the Gaussian log-densities.
LOG_2PI = float(np.log(2.0 * np.pi))


def safe_log(w):
    """``log(w)`` with ``log(0) = -inf`` and a zero (not NaN) gradient at ``w = 0``."""
    pos = w > 0
    return jnp.where(pos, jnp.log(jnp.where(pos, w, 1.0)), -jnp.inf)


def safe_norm(v):
    """``|v|`` over the last axis with a zero (not NaN) gradient at ``v = 0``."""
    sq = jnp.sum(v * v, axis=-1)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def inv_det_2x2(covs):
    """Closed-form inverse and determinant of ``(..., 2, 2)`` symmetric matrices."""
    a = covs[..., 0, 0]
    b = covs[..., 0, 1]
    d = covs[..., 1, 1]
    det = a * d - b * b
    inv = jnp.stack([jnp.stack([d, -b], -1), jnp.stack([-b, a], -1)], -2) / det[..., None, None]
    return inv, det


def bucket_size(n: int, minimum: int = 64) -> int:
    """Smallest power of two ``>= max(n, minimum)``: the padded batch size for ``n`` items."""
    n = max(int(n), int(minimum), 1)
    return 1 << (n - 1).bit_length()


def even_batch(fn, *xs, scalars=(), elementwise: bool = False):
    """``fn(*xs)`` for arrays ``xs`` of one batch shape ``(...)``, evaluated over the batch
    flattened to one axis and, when its size is odd, padded by copies of its last item; the
    result (a pytree of ``(n,)`` arrays) is cut back to ``(...)``. ``fn`` must treat the items
    independently, except for reductions that a repeated item cannot change (the sample
    loop's batch maximum of sample counts).

    Why: on the CPU, XLA compiles a loop over an odd number of items that contains an
    ``rsqrt`` to scalar code: the SM path danger index on 999,999 segments took 9x the time of
    1,000,000 (with 256-bit vectors the same numbers, bit for bit). One copied item restores
    the vector loop where ``fn`` materialises its result before the cut (the sample loops).
    Pass the coordinates as separate arrays: padding an ``(n, 2)`` array and slicing its
    columns afterwards cost 1.7x the even batch's time, padding its columns nothing
    measurable.

    An ``elementwise`` ``fn`` (the point danger indices) would fuse with the cut into one
    odd-length loop again (``optimization_barrier`` does not stop it on the CPU), so its padded
    batch, of ``2 m`` items with ``m`` even, runs as two rows of ``m`` through a two-trip
    ``lax.map``, whose rows are written before the cut: the SM danger index of 65,537 points
    took 0.22-0.33 ms that way against 1.0 ms unpadded (0.15-0.34 ms for 65,536).

    ``scalars`` are the other arguments ``fn`` reads (``eps``, ``ds``); an array among them (a
    per-item ``eps``) would need the same padding, so then ``fn`` runs on the batch as it is."""
    shape = jnp.shape(xs[0])
    n = math.prod(shape)
    if n % 2 == 0 or n == 1 or any(jnp.ndim(x) for x in scalars):
        return fn(*xs)
    flat = [jnp.reshape(x, (n,)) for x in xs]
    if not elementwise:
        out = fn(*(jnp.concatenate([x, x[-1:]]) for x in flat))
    else:
        m = 2 * -(-n // 4)  # two rows of an even length, 2 m >= n + 1

        def rows(x):
            return jnp.concatenate([x, jnp.broadcast_to(x[-1:], (2 * m - n,))]).reshape(2, m)

        out = jax.lax.map(lambda row: fn(*row), tuple(rows(x) for x in flat))
        out = jax.tree.map(lambda r: jnp.reshape(r, (2 * m,) + r.shape[2:]), out)
    return jax.tree.map(lambda r: jnp.reshape(r[:n], shape), out)
