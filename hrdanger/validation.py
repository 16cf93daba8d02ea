"""Input checks that name the argument and its value (method §11).

Value checks run only on concrete arrays: under ``jit`` the values are tracers and cannot be
inspected, so a jitted caller is responsible for its own inputs (shape checks still run, since
shapes are static).
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np


def is_concrete(x: Any) -> bool:
    """True when ``x`` holds actual values (not a tracer inside jit/vmap/grad)."""
    return not isinstance(x, jax.core.Tracer)


def _first_bad(arr: np.ndarray, bad: np.ndarray) -> str:
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    where = "" if arr.ndim == 0 else f"[{', '.join(map(str, idx))}]"
    return f"{where} = {arr[idx] if arr.ndim else arr.item()!r}"


def check_finite(name: str, x: Any) -> None:
    """Raise ``ValueError`` if any concrete entry of ``x`` is NaN or infinite."""
    if x is None or not is_concrete(x):
        return
    arr = np.asarray(x)
    if arr.dtype.kind not in "fc":
        return
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(f"{name} must be finite, got {name}{_first_bad(arr, bad)}")


def check_positive(name: str, x: Any, *, allow_zero: bool = False) -> None:
    """Raise ``ValueError`` unless every concrete entry of ``x`` is > 0 (or >= 0)."""
    if x is None or not is_concrete(x):
        return
    arr = np.asarray(x)
    check_finite(name, arr)
    bad = arr < 0 if allow_zero else arr <= 0
    if bad.any():
        rel = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {rel}, got {name}{_first_bad(arr, bad)}")


def check_last_dim(name: str, x: Any, size: int) -> None:
    """Raise ``ValueError`` unless ``x`` has at least one axis and its last axis is ``size``."""
    shape = np.shape(x)
    if len(shape) == 0 or shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got shape {tuple(shape)}")


def check_option(name: str, value: Any, options: tuple) -> None:
    if value not in options:
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
