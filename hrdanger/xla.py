"""XLA's CPU vector width: the one setting of the process that the engine's kernels gain from.

XLA compiles its CPU loops for 256-bit vectors by default, also on a CPU with AVX-512 (LLVM's
choice for CPUs that slow their clock on 512-bit instructions). On the development machine, an
AMD EPYC with AVX-512, 512-bit vectors made ``jax.jit(hd.path_danger_index)`` on a million
segments 1.6-2.2x faster and the dense edge-cost kernel 2.0-2.4x, while a summed ``erf`` over
the same points did not change (``docs/engine.md``, "XLA and the CPU"). The flag belongs to
the whole process and XLA reads it once, when its CPU backend starts (the process's first
computation), so a library cannot set it for its users: :func:`use_wide_vectors` asks for it,
and the ``hrnav`` command line and the test suite call it first thing. Float32 results differ
from the 256-bit ones by an ulp where XLA's vector and scalar ``rsqrt`` differ.
"""

from __future__ import annotations

import os
import warnings

__all__ = ["WIDE_VECTORS", "cpu_has_avx512", "cpu_info", "use_wide_vectors", "wide_vectors_on"]

#: The XLA flag: 512-bit vectors in the CPU loops.
WIDE_VECTORS = "--xla_cpu_prefer_vector_width=512"
_FLAG = "xla_cpu_prefer_vector_width"


def cpu_info(cpuinfo: str = "/proc/cpuinfo") -> dict[str, str]:
    """The first processor's fields in Linux's ``cpuinfo`` (``model name``, ``cpu family``,
    ``flags``, ...), as strings; empty where that file does not exist (another OS)."""
    fields: dict[str, str] = {}
    try:
        with open(cpuinfo) as f:
            for line in f:
                if not line.strip():
                    break  # the end of the first processor's block
                key, _, value = line.partition(":")
                fields.setdefault(key.strip(), value.strip())
    except OSError:
        return {}
    return fields


def cpu_has_avx512(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether the CPU has AVX-512 (``avx512f`` among the flags of Linux's ``cpuinfo``);
    ``False`` where that file does not exist (another OS: the default width stays)."""
    return "avx512f" in cpu_info(cpuinfo).get("flags", "").split()


def _backend_started() -> bool:
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - JAX moved it; assume the worst
        return True
    started = getattr(xla_bridge, "backends_are_initialized", None)
    return True if started is None else bool(started())


def wide_vectors_on() -> bool:
    """Whether ``XLA_FLAGS`` asks for 512-bit vectors (what XLA runs with, if its backend
    started after the flag was set)."""
    return f"{_FLAG}=512" in os.environ.get("XLA_FLAGS", "")


def use_wide_vectors() -> bool:
    """Ask XLA for 512-bit CPU vectors (:data:`WIDE_VECTORS`) on a CPU with AVX-512.

    Must run before the process's first JAX computation. Leaves ``XLA_FLAGS`` alone where it
    already names a vector width (the user's choice stands) and on a CPU without AVX-512; once
    JAX's backend has started it warns and changes nothing. Processes started afterwards
    inherit the flag through the environment.

    Returns:
      Whether 512-bit vectors are asked for.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if _FLAG in flags:
        return wide_vectors_on()
    if not cpu_has_avx512():
        return False
    if _backend_started():
        warnings.warn(
            "use_wide_vectors: JAX's backend has already started, so XLA keeps its vector "
            "width; call it before the first computation",
            stacklevel=2,
        )
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {WIDE_VECTORS}".strip()
    return True
