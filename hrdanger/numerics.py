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


def even_batch(fn, *xs, scalars=()):
    """``fn(*xs)`` for arrays ``xs`` of one batch shape ``(...)``, evaluated over the batch
    flattened to one axis and, when its size is odd, padded by a copy of its last item; the
    result (a pytree of ``(n,)`` arrays) is cut back to ``(...)``. ``fn`` must treat the items
    independently, except for reductions that a repeated item cannot change (the sample
    loop's batch maximum of sample counts).

    Why: on the CPU, XLA compiles a loop over an odd number of items that contains an
    ``rsqrt`` to scalar code: the SM path danger index on 999,999 segments took 9x the time of
    1,000,000 (with 256-bit vectors the same numbers, bit for bit). One copied item restores
    the vector loop. Pass
    the coordinates as separate arrays: padding an ``(n, 2)`` array and slicing its columns
    afterwards cost 1.7x the even batch's time, padding its columns nothing measurable. It
    helps where ``fn`` materialises its result before the cut (the sample loops): a purely
    elementwise ``fn`` fuses with the cut into one odd-length loop again, so the point
    danger indices do not use it (``docs/engine.md``). ``scalars`` are the other arguments
    ``fn`` reads (``eps``, ``ds``); an array among them (a per-item ``eps``) would need the
    same padding, so then ``fn`` runs on the batch as it is."""
    shape = jnp.shape(xs[0])
    n = math.prod(shape)
    if n % 2 == 0 or n == 1 or any(jnp.ndim(x) for x in scalars):
        return fn(*xs)
    flat = [jnp.reshape(x, (n,)) for x in xs]
    out = fn(*(jnp.concatenate([x, x[-1:]]) for x in flat))
    return jax.tree.map(lambda r: jnp.reshape(r[:n], shape), out)
