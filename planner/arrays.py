"""Row selection for the planner's small-row arrays: ``(k, 2)`` points, ``(m, 4)`` segments,
``(n, 3)`` states.

NumPy's advanced indexing of a 2-D array by rows copies each selected row in a loop of its
own (its "subspace" iteration), which on rows of two to four numbers costs several times what
``np.take`` and ``np.compress`` cost for the same rows. On the development machine (NumPy
2.4): 34,000 rows of a ``(60000, 4)`` float array gathered in 0.24 ms by ``a[idx]`` against
0.033 ms by ``np.take``; a boolean mask over 60,000 rows of two floats 0.45 ms against 0.039 ms
by ``np.compress``; writing 40,000 rows of two floats at scattered ids 0.39 ms by
``a[idx] = v`` against 0.084 ms through a view that makes each row one element. A replanning
tick selects tens of thousands of rows a dozen times, so the hot paths use these functions;
the results are the same arrays, bit for bit. Likewise the length of each row
(:func:`row_norms`): ``np.linalg.norm``'s reduction over an axis of two cost 12x the two
squared columns added (0.8 ms for 40,000 rows).
"""

from __future__ import annotations

import numpy as np

__all__ = ["take_rows", "put_rows", "row_norms"]


def take_rows(a: np.ndarray, sel) -> np.ndarray:
    """``a[sel]`` along the first axis, for integer ids or a boolean mask ``sel`` (a copy,
    as advanced indexing gives)."""
    sel = np.asarray(sel)
    if sel.dtype == bool:
        if sel.shape != a.shape[:1]:
            raise IndexError(
                f"take_rows: boolean mask of shape {sel.shape} does not match the {a.shape[0]} rows"
            )
        return np.compress(sel, a, axis=0)
    return np.take(a, sel, axis=0)


def put_rows(a: np.ndarray, ids, values) -> None:
    """``a[ids] = values`` for a C-contiguous 2-D ``a`` and integer ``ids (k,)``, with
    ``values`` broadcast to ``(k, a.shape[1])``: each row written as one element of a view
    (anything else falls back to advanced indexing)."""
    ids = np.asarray(ids)
    if (
        a.ndim != 2
        or a.shape[1] == 0
        or not a.flags.c_contiguous
        or ids.dtype == bool
        or ids.ndim != 1
    ):
        a[ids] = values
        return
    row = np.dtype((np.void, a.strides[0]))
    v = np.asarray(values, dtype=a.dtype)
    v = np.ascontiguousarray(np.broadcast_to(v, (ids.shape[0], a.shape[1])))
    a.view(row)[:, 0][ids] = v.view(row)[:, 0]


def row_norms(d: np.ndarray) -> np.ndarray:
    """``sqrt(sum_i d[..., i]^2)`` over the short last axis of ``d (..., D)``, the squared
    columns added in turn: the bits of ``np.linalg.norm(d, axis=-1)`` and of
    ``np.sqrt(np.sum(d * d, axis=-1))`` (which add fewer than eight terms in order), several
    times faster on ``(k, 2)`` and ``(k, 3)`` rows."""
    total = d[..., 0] * d[..., 0]
    for i in range(1, d.shape[-1]):
        total = total + d[..., i] * d[..., i]
    return np.sqrt(total)
