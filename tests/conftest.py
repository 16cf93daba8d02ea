"""Shared test setup.

Two CPU devices are made visible before JAX starts so that the sharding tests can run in
process. The suite runs JAX's default dtype (float32), as users do; the engine's tests switch
float64 on for themselves (``tests/hrdanger/conftest.py``) to compare formulas with SciPy at
1e-12.

Strict mode: with ``HRDANGER_STRICT=1`` (``.ci/run`` sets it) every skip is a failure — a test
that needs a dataset, a system package (software Vulkan for the viewer's screenshot) or an
optional dependency cannot skip unseen in CI. On a developer's machine those tests skip, with
the reason in the summary (``-ra``).
"""

import os

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")


import pathlib  # noqa: E402

import pytest  # noqa: E402

STRICT = os.environ.get("HRDANGER_STRICT", "") == "1"


def _strict_failure(report) -> None:
    """Turn a skipped report into a failure that names the skip's reason."""
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = "failed"
    report.longrepr = f"skipped under HRDANGER_STRICT=1, where nothing may skip: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if STRICT and report.skipped and not hasattr(report, "wasxfail"):
        _strict_failure(report)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if STRICT and report.skipped:  # a module-level importorskip
        _strict_failure(report)


@pytest.fixture(scope="session")
def biwi_dir() -> pathlib.Path:
    """The BIWI dataset folder from HRDANGER_DATA; skipped when unset (a failure in strict
    mode and in CI, so real-data tests never skip there)."""
    path = os.environ.get("HRDANGER_DATA")
    if not path:
        if os.environ.get("CI"):
            raise RuntimeError("HRDANGER_DATA must be set in CI so real-data tests never skip")
        pytest.skip("HRDANGER_DATA is not set")
    p = pathlib.Path(path)
    if not (p / "seq_hotel" / "obsmat.txt").exists():
        raise FileNotFoundError(f"HRDANGER_DATA={path!r} holds no seq_hotel/obsmat.txt")
    return p
