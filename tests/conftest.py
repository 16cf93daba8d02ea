"""Shared test setup.

Two CPU devices are made visible before JAX starts so that the sharding tests can run in
process. The suite runs JAX's default dtype (float32), as users do; the engine's tests switch
float64 on for themselves (``tests/hrdanger/conftest.py``) to compare formulas with SciPy at
1e-12.
"""

import os

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")


import pathlib  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def biwi_dir() -> pathlib.Path:
    """The BIWI dataset folder from HRDANGER_DATA; skipped (never in CI) when unset."""
    path = os.environ.get("HRDANGER_DATA")
    if not path:
        if os.environ.get("CI"):
            raise RuntimeError("HRDANGER_DATA must be set in CI so real-data tests never skip")
        pytest.skip("HRDANGER_DATA is not set")
    p = pathlib.Path(path)
    if not (p / "seq_hotel" / "obsmat.txt").exists():
        raise FileNotFoundError(f"HRDANGER_DATA={path!r} holds no seq_hotel/obsmat.txt")
    return p
