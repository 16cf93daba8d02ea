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

# The vector width `hrnav` runs with (512 bits on a CPU with AVX-512), for the suite and the
# processes it starts; the notebooks run in their own kernels with XLA's default.
from hrdanger.xla import use_wide_vectors  # noqa: E402

use_wide_vectors()


import atexit  # noqa: E402
import pathlib  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402

from planner.app.jax_cache import cache_environ, setup_jax_cache  # noqa: E402


def _suite_compilation_cache() -> None:
    """One persistent compilation cache for the whole test run, in a fresh temporary folder
    removed at the end, so nothing of the user's cache (``~/.cache/hrnav/jax``) is read or
    written. The first process of the run (pytest, or its xdist controller) makes the folder
    and names it in ``HRDANGER_TEST_JAX_CACHE_DIR``; everything it starts inherits that (the
    xdist workers, the ``hrnav`` subprocesses, a benchmark's Dask workers, through
    ``HRNAV_JAX_CACHE``; the notebooks' Jupyter kernels, which set up no cache of their own,
    through JAX's ``JAX_COMPILATION_CACHE_*`` options with the same settings), so each kernel
    compiles once in the run, not once per process, and once per module (``jax.clear_caches()``
    after each module, below, drops only the compiled code in memory). The cache is the command
    line's (``setup_jax_cache``: locked, as the processes share it).
    ``HRDANGER_TEST_JAX_CACHE=off`` runs without it; a test of the cache names its own folder
    (``tests/planner/app/test_benchmark.py``)."""
    if os.environ.get("HRDANGER_TEST_JAX_CACHE", "").lower() == "off":
        os.environ["HRNAV_JAX_CACHE"] = "off"
        return
    where = os.environ.get("HRDANGER_TEST_JAX_CACHE_DIR")
    if not where:
        where = tempfile.mkdtemp(prefix="hrdanger-test-jax-cache-")
        os.environ["HRDANGER_TEST_JAX_CACHE_DIR"] = where
        atexit.register(shutil.rmtree, where, ignore_errors=True)
    os.environ["HRNAV_JAX_CACHE"] = where
    os.environ.update(cache_environ(where))


_suite_compilation_cache()

import jax  # noqa: E402
import pytest  # noqa: E402

from hrdanger.datasets.folders import data_folders  # noqa: E402

setup_jax_cache()

STRICT = os.environ.get("HRDANGER_STRICT", "") == "1"


def _strict_failure(report) -> None:
    """Turn a skipped report into a failure that names the skip's reason."""
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = "failed"
    report.longrepr = f"skipped under HRDANGER_STRICT=1, where nothing may skip: {reason}"


@pytest.fixture(scope="module", autouse=True)
def _release_compiled_code():
    """Drop JAX's compiled executables after each test module. Each executable keeps a few
    memory mappings, and the whole suite compiles tens of thousands of them: in one process
    they pass Linux's default limit of 65,530 mappings (``vm.max_map_count``), and XLA then
    crashes on a failed ``mmap`` (a segmentation fault while compiling). One module's
    kernels stay warm for its own tests."""
    yield
    jax.clear_caches()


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


def _need(part: str, what: str) -> pathlib.Path:
    """The ``part`` of the data folder ``HRDANGER_DATA`` names; skipped outside CI when absent.

    In CI (``CI`` set) a missing folder or part is an error, so real-data tests never skip there.
    """
    env = os.environ.get("HRDANGER_DATA")
    if not env:
        if os.environ.get("CI"):
            raise RuntimeError("HRDANGER_DATA must be set in CI so real-data tests never skip")
        pytest.skip("HRDANGER_DATA is not set")
    folders = data_folders(env)
    path = getattr(folders, part) if part != "root" else folders.root
    if path is None:
        msg = f"HRDANGER_DATA={env!r} holds no {what}"
        if os.environ.get("CI"):
            raise RuntimeError(msg)
        pytest.skip(msg)
    return path


@pytest.fixture(scope="session")
def data_root() -> pathlib.Path:
    """The data folder HRDANGER_DATA names (``biwi/``, ``ucy/``, ``eth-ucy/``; or BIWI alone)."""
    return _need("root", "data folder")


@pytest.fixture(scope="session")
def biwi_dir() -> pathlib.Path:
    """The BIWI part of the data folder (it holds ``seq_eth/`` and ``seq_hotel/``)."""
    p = _need("biwi", "BIWI folder (biwi/ or seq_eth/ and seq_hotel/)")
    for seq in ("seq_eth", "seq_hotel"):
        if not (p / seq / "obsmat.txt").exists():
            raise FileNotFoundError(f"{p / seq / 'obsmat.txt'} is missing")
    return p


@pytest.fixture(scope="session")
def ucy_dir() -> pathlib.Path:
    """The UCY part of the data folder (``zara01/``, ``zara02/``, ``students03/``)."""
    p = _need("ucy", "ucy/ folder")
    for scene in ("zara01", "zara02", "students03"):
        if not (p / scene / "obsmat.txt").exists():
            raise FileNotFoundError(f"{p / scene / 'obsmat.txt'} is missing")
    return p


@pytest.fixture(scope="session")
def ethucy_dir() -> pathlib.Path:
    """The ETH/UCY benchmark part of the data folder (``<scene>/{train,val,test}/*.txt``)."""
    p = _need("eth_ucy", "eth-ucy/ folder")
    for scene in ("eth", "hotel", "univ", "zara1", "zara2"):
        for split in ("train", "val", "test"):
            if not any((p / scene / split).glob("*.txt")):
                raise FileNotFoundError(f"{p / scene / split} holds no .txt file")
    return p


def pytest_collection_modifyitems(config, items):
    """The files with ``slow`` cases first, the rest after, each in collection order.

    ``make test`` runs whole files on the xdist workers (``--dist loadfile``), handed out in
    this order as workers come free: with the long files first and the many short ones last,
    the workers finish at about the same time (longest first is the classic rule for
    balancing jobs over machines), where a long file handed out last keeps one worker busy
    while the other waits."""
    slow_files = {item.path for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.path not in slow_files)  # (stable: otherwise as collected)
