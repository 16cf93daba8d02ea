"""SM variance, GMM density and GMR conditioning against independent references."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd
from hrdanger import reference as ref


@pytest.mark.parametrize(
    "params",
    [
        dict(),
        dict(v_ln=1.4, dt=0.1, sigma2_lt=0.8),
        dict(dt=0.05, sigma2_lt=0.3, sigma2_v0=0.07),
        dict(dt=0.4, sigma2_lt=1.5, sigma2_v0=0.2),
    ],
)
def test_variance_closed_form_equals_recursion(params):
    model = hd.StochasticModel(**params)
    rec = hd.covariance_recursion(model, 200)[:, 0, 0]
    k = jnp.arange(201, dtype=jnp.float64)
    closed = np.asarray(model.position_variance_steps(k))
    np.testing.assert_allclose(closed[1:], rec[1:], rtol=1e-12, atol=0)
    assert closed[0] == rec[0] == 0.0


def test_lateral_variance_matches_reference_and_floor():
    model = hd.StochasticModel(sigma2_v0=0.01)
    p = np.linspace(-2.0, 8.0, 101)
    np.testing.assert_allclose(
        model.lateral_variance(p), ref.sm_variance(p, sigma2_v0=0.01), rtol=1e-13
    )
    paper = hd.StochasticModel()
    assert float(paper.lateral_variance(0.05)) == pytest.approx(1e-6)  # k < 1: floored


def test_gmm_log_pdf_matches_scipy(rng, gmm3):
    x = rng.normal(size=(50, 2)) * 2
    expect = np.log(ref.gmm_pdf(gmm3.weights, gmm3.means, gmm3.covs, x))
    np.testing.assert_allclose(gmm3.log_pdf(x), expect, rtol=1e-12)
    np.testing.assert_allclose(gmm3.pdf(x), np.exp(expect), rtol=1e-12)


def test_gmr_matches_gmr_package(gmm3):
    from gmr import GMM as RefGMM

    g = RefGMM(
        n_components=3,
        priors=np.asarray(gmm3.weights),
        means=np.asarray(gmm3.means),
        covariances=np.asarray(gmm3.covs),
    )
    gmr = hd.GMR(gmm3)
    for p_ln in (-0.5, 0.3, 1.7, 4.0):
        cond = g.condition([0], np.array([p_ln]))
        beta, mean, var = gmr.conditional(jnp.asarray(p_ln))
        np.testing.assert_allclose(beta, cond.priors, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(mean, cond.means[:, 0], rtol=1e-9)
        np.testing.assert_allclose(var, cond.covariances[:, 0, 0], rtol=1e-9)
        m = float(np.sum(cond.priors * cond.means[:, 0]))
        tot = float(np.sum(cond.priors * (cond.covariances[:, 0, 0] + cond.means[:, 0] ** 2)))
        mm, vv = gmr.mean_var(jnp.asarray(p_ln), kind="total")
        np.testing.assert_allclose([mm, vv], [m, tot - m**2], rtol=1e-9)
        lt = np.linspace(-2, 2, 7)
        expect = [cond.to_probability_density(np.array([[v]]))[0] for v in lt]
        np.testing.assert_allclose(gmr.pdf(lt, p_ln), expect, rtol=1e-9)


def test_mixture_gmr_conditional_is_the_class_weighted_gmr_package_conditionals(gmm3):
    # classes of 3 and 2 components; at p_ln = 12 every component of the first class is
    # hundreds of nats down, so only a per-class normalisation keeps its beta summing to w_c
    from gmr import GMM as RefGMM

    two = hd.GMM(
        weights=jnp.array([0.6, 0.4]),
        means=jnp.array([[8.0, 0.5], [11.0, -0.3]]),
        covs=jnp.array([[[0.6, 0.1], [0.1, 0.2]], [[0.4, -0.05], [-0.05, 0.1]]]),
    )
    mix = hd.combine_gmrs([hd.GMR(gmm3), hd.GMR(two)], counts=[30, 10])
    refs = [
        RefGMM(
            n_components=g.weights.shape[0],
            priors=np.asarray(g.weights),
            means=np.asarray(g.means),
            covariances=np.asarray(g.covs),
        )
        for g in (gmm3, two)
    ]
    for p_ln in (-0.5, 1.7, 4.0, 12.0):
        conds = [r.condition([0], np.array([p_ln])) for r in refs]
        beta, mean, var = mix.conditional(jnp.asarray(p_ln))
        expect = np.concatenate([w * c.priors for w, c in zip((0.75, 0.25), conds)])
        np.testing.assert_allclose(beta, expect, rtol=1e-9, atol=1e-300)
        np.testing.assert_allclose(np.sum(beta[:3]), 0.75, rtol=1e-12)
        np.testing.assert_allclose(mean, np.concatenate([c.means[:, 0] for c in conds]), rtol=1e-9)
        np.testing.assert_allclose(
            var, np.concatenate([c.covariances[:, 0, 0] for c in conds]), rtol=1e-9
        )


def test_combine_gmms_priors(gmm3):
    other = hd.GMM(jnp.array([1.0]), jnp.array([[2.0, 1.0]]), jnp.array([[[0.2, 0.0], [0.0, 0.1]]]))
    comb = hd.combine_gmms([gmm3, other], counts=[30, 10])
    np.testing.assert_allclose(comb.weights, np.r_[np.asarray(gmm3.weights) * 0.75, 0.25])
    assert float(jnp.sum(comb.weights)) == pytest.approx(1.0)
    mix = hd.combine_gmrs([hd.GMR(gmm3), hd.GMR(other)], counts=[30, 10])
    lt, ln = jnp.linspace(-1, 1, 5), 1.5
    expect = 0.75 * hd.GMR(gmm3).pdf(lt, ln) + 0.25 * hd.GMR(other).pdf(lt, ln)
    np.testing.assert_allclose(mix.pdf(lt, ln), expect, rtol=1e-12)


def test_models_are_pytrees_under_jit_and_vmap(gmm3):
    models = jax.vmap(lambda s: hd.StochasticModel(sigma2_lt=s))(jnp.array([0.3, 0.5, 0.9]))
    var = jax.jit(jax.vmap(lambda m: m.lateral_variance(3.0)))(models)
    np.testing.assert_allclose(var, [ref.sm_variance(3.0, sigma2_lt=s) for s in (0.3, 0.5, 0.9)])
    lp = jax.jit(lambda g, x: g.log_pdf(x))(gmm3, jnp.zeros(2))
    assert np.isfinite(lp)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(sigma2_lt=0.0), "sigma2_lt"),
        (dict(v_ln=-1.2), "v_ln"),
        (dict(dt=float("nan")), "dt"),
        (dict(sigma2_v0=-0.1), "sigma2_v0"),
    ],
)
def test_sm_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        hd.StochasticModel(**kwargs)


def test_gmm_bad_inputs():
    with pytest.raises(ValueError, match="positive definite"):
        hd.GMM(jnp.ones(1), jnp.zeros((1, 2)), jnp.array([[[1.0, 2.0], [2.0, 1.0]]]))
    with pytest.raises(ValueError, match="weights"):
        hd.GMM(-jnp.ones(1), jnp.zeros((1, 2)), jnp.eye(2)[None])
    with pytest.raises(ValueError, match="shapes"):
        hd.GMM(jnp.ones(2), jnp.zeros((1, 2)), jnp.eye(2)[None])
    # any dimension: the covariances must match the means and be positive definite
    with pytest.raises(ValueError, match=r"means \(K, d\), covs \(K, d, d\)"):
        hd.GMM(jnp.ones(1), jnp.zeros((1, 3)), jnp.eye(2)[None])
    bad3 = jnp.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 2.0], [0.0, 2.0, 1.0]]])
    with pytest.raises(ValueError, match=r"covs\[0\] must be positive definite"):
        hd.GMM(jnp.ones(1), jnp.zeros((1, 3)), bad3)
    assert hd.GMM(jnp.ones(1), jnp.zeros((1, 3)), jnp.eye(3)[None]).dim == 3


def test_only_the_line_integral_gmm_is_a_line_gmm(gmm3):
    # the one predicate the engine and the planner share to pick the line-integral kernel
    for pdi in hd.models.GMM_PDI:
        assert hd.models.is_line_gmm(dataclasses.replace(gmm3, pdi=pdi)) is (pdi == "line")
    assert not hd.models.is_line_gmm(hd.StochasticModel())
    assert not hd.models.is_line_gmm(hd.GMR(gmm3))
    assert not hd.models.is_line_gmm(hd.load_models()["sm_timed"])
