"""The persistent XLA compilation cache of the command line and of the experiment's workers."""

from __future__ import annotations

import os
from pathlib import Path

import jax

__all__ = ["CACHE_MAX_BYTES", "cache_environ", "setup_jax_cache"]

#: The cache's size limit: past it the least recently used entries are deleted. Any limit
#: also turns on JAX's file lock around every read and write of the cache, which processes
#: sharing one cache (a benchmark's workers, the test suite's) need: without it a process can
#: read an entry that another is still writing.
CACHE_MAX_BYTES = 4 << 30


def _cache_options(where: str) -> dict:
    """JAX's options for a cache in folder ``where``: every kernel written, whatever its
    compile time or size, at most :data:`CACHE_MAX_BYTES`."""
    return {
        "jax_compilation_cache_dir": where,
        "jax_persistent_cache_min_compile_time_secs": 0.0,
        "jax_persistent_cache_min_entry_size_bytes": 0,
        "jax_compilation_cache_max_size": CACHE_MAX_BYTES,
    }


def cache_environ(where: str) -> dict:
    """The same options as environment variables (``JAX_COMPILATION_CACHE_DIR``, ...), which
    JAX reads when it is imported: for processes that set up no cache themselves (a Jupyter
    kernel started by the test suite)."""
    return {name.upper(): str(value) for name, value in _cache_options(where).items()}


def setup_jax_cache() -> None:
    """Persistent XLA compilation cache for the command line (``HRNAV_JAX_CACHE``, default
    ``~/.cache/hrnav/jax``; ``off`` disables it): the danger kernels compile once per machine
    instead of once per run. At most :data:`CACHE_MAX_BYTES`, locked (several processes share
    it)."""
    where = os.environ.get("HRNAV_JAX_CACHE", str(Path.home() / ".cache" / "hrnav" / "jax"))
    if where.lower() == "off":
        return
    for name, value in _cache_options(where).items():
        jax.config.update(name, value)
