import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd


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
