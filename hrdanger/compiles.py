"""Counting XLA compilations, to prove that steady-state calls compile nothing."""

from __future__ import annotations

import contextlib
import threading

import jax

_EVENT = "/jax/core/compile/backend_compile_duration"
_lock = threading.Lock()
_count = 0
_installed = False


def _listener(event: str, duration: float, **kwargs) -> None:
    global _count
    if event == _EVENT:
        with _lock:
            _count += 1


def compile_count() -> int:
    """Number of XLA backend compilations in this process since the counter was installed.

    The listener is installed on first use. The event also fires on persistent-cache hits
    (JAX 0.10), so leave the persistent compilation cache off when counting.
    """
    global _installed
    if not _installed:
        jax.monitoring.register_event_duration_secs_listener(_listener)
        _installed = True
    return _count


@contextlib.contextmanager
def count_compilations():
    """Context manager yielding a callable that returns the compilations inside the block."""
    start = compile_count()
    box = {"n": 0}

    def n() -> int:
        return box["n"] if box.get("done") else compile_count() - start

    try:
        yield n
    finally:
        box["n"] = compile_count() - start
        box["done"] = True
