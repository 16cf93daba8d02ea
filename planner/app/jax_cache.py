"""The persistent XLA compilation cache of the command line and of the experiment's workers."""

from __future__ import annotations

import os
from pathlib import Path

import jax

__all__ = ["setup_jax_cache"]


def setup_jax_cache() -> None:
    """Persistent XLA compilation cache for the command line (``HRNAV_JAX_CACHE``, default
    ``~/.cache/hrnav/jax``; ``off`` disables it): the danger kernels compile once per machine
    instead of once per run."""
    where = os.environ.get("HRNAV_JAX_CACHE", str(Path.home() / ".cache" / "hrnav" / "jax"))
    if where.lower() == "off":
        return
    jax.config.update("jax_compilation_cache_dir", where)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
