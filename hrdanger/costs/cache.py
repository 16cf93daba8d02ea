"""What repeated eager edge-cost calls can share, held by the caller: :class:`EdgeCostCache`.

A replanner costs a few dozen to a few thousand edges ten times a second with the same model
and settings. Three things of such a call do not change from one call to the next, and each
costs more to redo than a small call's kernels: the region polygon (a device round trip), the
model and scalars on the device (``device_put`` costs about 0.2 ms a leaf in Python), and the
compilation of the kernel variants (:func:`hrdanger.warm_up`). The cache keeps them for as long
as its holder lives; nothing is kept in module globals.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Any

import jax
import numpy as np

from hrdanger.numerics import bucket_size
from hrdanger.regions import region_polygon

__all__ = ["EdgeCostCache"]

_region_polygon_jit = jax.jit(region_polygon)


class EdgeCostCache:
    """Host-side state that eager :func:`hrdanger.edge_costs` calls with one model can share.

    Pass the same instance to every call (``edge_costs(..., cache=c)``,
    ``edge_costs_start(..., cache=c)``, ``warm_up(..., cache=c)``); calls without one build what
    they need afresh and keep nothing. The results are the same with or without a cache, bit
    for bit: it stores only what the calls would compute again from the same values.

    What it keeps:

    - the gate's region polygon per model (by value), horizon and dtype;
    - the model and scalars placed on the device (by value);
    - which kernel configurations :func:`hrdanger.warm_up` has compiled, so that calling it
      before every engine call costs a lookup once the configuration is warm.

    Args:
      max_entries: how many polygons and device-side argument sets it keeps; past that it
        starts afresh (a caller that cycles through more models gains nothing from it).
    """

    def __init__(self, max_entries: int = 64):
        if int(max_entries) < 1:
            raise ValueError(f"max_entries must be >= 1, got {max_entries!r}")
        self.max_entries = int(max_entries)
        self._polygons: dict = {}
        self._on_device: dict = {}
        self._warm: set = set()

    def polygon(self, model, horizon, dtype) -> np.ndarray:
        """The compacted region polygon of ``model`` at ``horizon`` in ``dtype`` (NumPy
        ``(M, 2)``, ``M`` a power of two): :func:`hrdanger.region_polygon` without its repeated
        vertices, so that the gate loops over fewer of them."""

        def make():
            return _compact_polygon(np.asarray(_region_polygon_jit(model, horizon)).astype(dtype))

        return self._by_value(self._polygons, (np.dtype(dtype).str, float(horizon)), model, make)

    def on_device(self, tree):
        """``jax.device_put(tree)`` of a pytree of NumPy leaves, kept by value."""
        return self._by_value(self._on_device, None, tree, lambda: jax.device_put(tree))

    def is_warm(self, config: Hashable) -> bool:
        """Whether :func:`hrdanger.warm_up` has compiled the kernel configuration ``config``."""
        return config in self._warm

    def mark_warm(self, config: Hashable) -> None:
        """Record that the kernels of ``config`` are compiled."""
        self._warm.add(config)

    def clear(self) -> None:
        """Forget everything (compiled kernels stay compiled: they belong to JAX)."""
        self._polygons.clear()
        self._on_device.clear()
        self._warm.clear()

    def _by_value(self, store: dict, tag, tree, make: Callable[[], Any]):
        """``make()`` kept in ``store`` under ``tag`` and the values of ``tree``'s (NumPy)
        leaves; ``store`` is emptied when it is full."""
        leaves, treedef = jax.tree.flatten(tree)
        key = (tag, treedef) + tuple(
            (np.asarray(x).dtype.str, np.shape(x), np.asarray(x).tobytes()) for x in leaves
        )
        out = store.get(key)
        if out is None:
            if len(store) >= self.max_entries:
                store.clear()
            out = store[key] = make()
        return out


def _compact_polygon(poly: np.ndarray) -> np.ndarray:
    """Drop repeated vertices of a padded polygon, then pad to a power-of-two vertex count."""
    keep = np.r_[True, np.any(poly[1:] != poly[:-1], axis=1)]
    if keep.sum() > 1 and np.all(poly[0] == poly[-1]):
        keep[-1] = False
    v = poly[keep]
    m = bucket_size(len(v), minimum=4)
    return np.concatenate([v, np.repeat(v[-1:], m - len(v), axis=0)])
