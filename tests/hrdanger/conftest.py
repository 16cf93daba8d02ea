"""The engine's tests (and the data layer's, below) run in float64.

The formulas are compared with SciPy, scikit-learn and ``gmr`` at 1e-12, which float32 cannot
reach; the float32 paths are exercised by passing float32 arrays explicitly. The rest of the
suite runs JAX's default float32 (``tests/conftest.py``). ``jax.enable_x64`` is a thread-local
setting, entered here once per test module, before the module's own fixtures are built (so a
module-scoped fixture computes in float64 too); a module-level constant is built before any
fixture, so the tests build their float64 arrays inside the tests or in fixtures.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd


@pytest.fixture(scope="module", autouse=True)
def float64():
    with jax.enable_x64(True):
        yield


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def gmm3():
    """A correlated three-component mixture shaped like the human-frame class models."""
    return hd.GMM(
        weights=jnp.array([0.5, 0.3, 0.2]),
        means=jnp.array([[1.0, 0.0], [2.5, 0.6], [3.0, -0.8]]),
        covs=jnp.array(
            [
                [[0.40, 0.02], [0.02, 0.05]],
                [[0.50, 0.15], [0.15, 0.12]],
                [[0.30, -0.10], [-0.10, 0.09]],
            ]
        ),
    )


@pytest.fixture
def gmm3_paths(gmm3):
    """``gmm3`` once for each code path of the edge costs: the default ``pdi="conditional"``
    (its DI summed over the sample points, as SM and GMR; ``"box"`` differs from it only in the
    point kernel, checked in ``test_danger.py``) and the paper's line integral ``"line"``."""
    return gmm3, dataclasses.replace(gmm3, pdi="line")
