"""Small numerical helpers that several engine modules share.

Each exists once here, so that a guard (a zero gradient at a singular point, say) cannot differ
between the modules that use it.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = ["LOG_2PI", "bucket_size", "inv_det_2x2", "safe_log", "safe_norm"]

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
