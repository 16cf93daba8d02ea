"""Every public function under jit, vmap and grad, in float32 and float64 (method §12)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd


@pytest.fixture(params=[jnp.float32, jnp.float64], ids=["f32", "f64"])
def dtype(request):
    return request.param


def _tol(dtype):
    """How closely the same function agrees under jit and vmap: float32 reorders its sums at
    its own rounding, float64 at its own."""
    return 1e-5 if dtype == jnp.float32 else 1e-12


def _models(gmm3, dtype):
    cast = lambda m: jax.tree.map(lambda x: jnp.asarray(x, dtype), m)  # noqa: E731
    return [cast(hd.StochasticModel()), cast(hd.GMR(gmm3)), cast(gmm3)]


def test_danger_functions_jit_vmap_grad(gmm3, dtype, rng):
    q = jnp.asarray(rng.uniform([-0.5, -1.0], [4.0, 1.0], (6, 2)), dtype)
    b = q + jnp.asarray([1.0, 0.3], dtype)
    for model in _models(gmm3, dtype):
        di = jax.jit(hd.danger_index)(model, q)
        assert di.dtype == dtype and di.shape == (6,)
        vm = jax.vmap(hd.danger_index, (None, 0))(model, q)
        np.testing.assert_allclose(vm, di, rtol=_tol(dtype))
        pdi = jax.jit(hd.path_danger_index)(model, q, b)
        assert pdi.dtype == dtype
        np.testing.assert_allclose(
            jax.vmap(hd.path_danger_index, (None, 0, 0))(model, q, b), pdi, rtol=_tol(dtype)
        )
        g = jax.grad(lambda bb, m=model: jnp.sum(hd.path_danger_index(m, q, bb)))(b)
        assert g.dtype == dtype and np.all(np.isfinite(g))


def test_regions_and_frames_under_transforms(gmm3, dtype):
    poses = jnp.asarray([[0.0, 0.0, 0.1], [1.0, 2.0, -2.0]], dtype)
    for model in _models(gmm3, dtype):
        reg = jax.jit(hd.future_region)(model, poses)
        assert reg.dtype == dtype
        np.testing.assert_allclose(
            jax.vmap(hd.future_region, (None, 0))(model, poses),
            reg,
            rtol=_tol(dtype),
            atol=_tol(dtype),
        )
    pts = jnp.ones((2, 2), dtype)
    f = jax.jit(jax.vmap(hd.to_human_frame))
    np.testing.assert_allclose(hd.from_human_frame(f(pts, poses), poses), pts, atol=_tol(dtype))
    g = jax.grad(lambda th: jnp.sum(hd.to_human_frame(pts, poses.at[:, 2].set(th))))(poses[:, 2])
    assert np.all(np.isfinite(g))


def test_fit_gmm_under_jit_and_vmap(rng):
    x = jnp.asarray(rng.normal(size=(2, 400, 2)) + np.array([[[0.0, 0.0]], [[5.0, 1.0]]]))
    fit = lambda xi: hd.fit_gmm(xi, 2, tol=0.0, max_iter=15).log_likelihood  # noqa: E731
    batched = jax.jit(jax.vmap(fit))(x)
    np.testing.assert_allclose(batched, [fit(x[0]), fit(x[1])], rtol=1e-10)


def test_model_parameters_have_gradients(gmm3):
    # the SM calibration and any learning on top differentiate through the model leaves
    q = jnp.array([[2.0, 0.3], [3.0, -0.2]])
    g = jax.grad(lambda s2: jnp.sum(hd.danger_index(hd.StochasticModel(sigma2_lt=s2), q)))(0.5)
    assert np.isfinite(g) and g != 0
    gc = jax.grad(lambda c: jnp.sum(hd.danger_index(hd.GMM(gmm3.weights, gmm3.means, c), q)))(
        gmm3.covs
    )
    assert np.all(np.isfinite(gc))
