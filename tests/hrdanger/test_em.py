"""EM against scikit-learn's GaussianMixture from the same initialisation, and its properties."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from sklearn.cluster import KMeans
from sklearn.mixture import GaussianMixture

import hrdanger as hd
from hrdanger import reference as ref
from hrdanger.compiles import count_compilations


def _blobs(rng, n=3000):
    centres = np.array([[0.5, 0.0], [2.0, 0.8], [3.0, -1.0], [4.0, 0.2]])
    lab = rng.integers(0, 4, n)
    x = centres[lab] + rng.normal(size=(n, 2)) @ np.array([[0.4, 0.1], [0.0, 0.2]])
    return x + np.array([100.0, -50.0])  # far from the origin: covariances must be centred


#: scikit-learn run for a fixed number of iterations (``tol=0``, as the engine is compared at
#: equal iterations) warns that it did not converge: expected, so not shown.
FIXED_ITERATIONS = pytest.mark.filterwarnings(
    "ignore:Best performing initialization did not converge:sklearn.exceptions.ConvergenceWarning"
)


@FIXED_ITERATIONS
@pytest.mark.parametrize("k", [3, 6])
def test_em_matches_sklearn_from_same_labels(rng, k):
    x = _blobs(rng)
    # scikit-learn's own k-means initialisation: the labels of KMeans(n_init=1) seeded as it seeds
    labels = KMeans(n_clusters=k, n_init=1, random_state=np.random.RandomState(0)).fit(x).labels_
    sk = GaussianMixture(k, tol=0, max_iter=40, init_params="kmeans", random_state=0).fit(x)
    res = hd.fit_gmm(x, k, init=jnp.asarray(labels), tol=0.0, max_iter=40)
    assert int(res.n_iter) == sk.n_iter_ == 40
    assert float(res.log_likelihood) == pytest.approx(sk.score(x), abs=1e-9)
    assert float(res.history[-1]) == pytest.approx(sk.lower_bound_, abs=1e-9)
    np.testing.assert_allclose(res.gmm.means, sk.means_, rtol=1e-7)
    np.testing.assert_allclose(res.gmm.weights, sk.weights_, rtol=1e-6, atol=1e-9)


def _blobs_nd(rng, d, n=3000, k=5):
    centres = rng.uniform(-3.0, 3.0, (k, d))
    x = centres[rng.integers(0, k, n)] + rng.normal(scale=0.4, size=(n, d))
    return x + 50.0  # far from the origin: covariances must be centred


@FIXED_ITERATIONS
@pytest.mark.parametrize("d", [1, 3, 6])
def test_em_in_any_dimension_matches_sklearn_from_same_labels(rng, d):
    x = _blobs_nd(rng, d)
    labels = KMeans(n_clusters=4, n_init=1, random_state=np.random.RandomState(0)).fit(x).labels_
    sk = GaussianMixture(4, tol=0, max_iter=30, init_params="kmeans", random_state=0).fit(x)
    res = hd.fit_gmm(x, 4, init=jnp.asarray(labels), tol=0.0, max_iter=30)
    assert res.gmm.means.shape == (4, d) and res.gmm.covs.shape == (4, d, d)
    assert res.gmm.dim == d
    assert float(res.log_likelihood) == pytest.approx(sk.score(x), abs=1e-9)
    assert float(res.history[-1]) == pytest.approx(sk.lower_bound_, abs=1e-9)
    np.testing.assert_allclose(res.gmm.means, sk.means_, rtol=1e-9)
    np.testing.assert_allclose(res.gmm.covs, sk.covariances_, rtol=1e-6, atol=1e-9)
    # BIC with the free parameters of full covariances, as scikit-learn counts them
    assert float(res.bic(x)) == pytest.approx(sk.bic(x), rel=1e-9)
    # the mixture's density in d dimensions against SciPy
    w, m, c = (np.asarray(a) for a in (res.gmm.weights, res.gmm.means, res.gmm.covs))
    pts = x[:40]
    expect = np.log(ref.gmm_pdf(w, m, c, pts))
    np.testing.assert_allclose(res.gmm.log_pdf(jnp.asarray(pts)), expect, rtol=1e-10)
    # k-means initialisation in d dimensions reaches scikit-learn's best of five
    km = hd.fit_gmm(x, 5, tol=1e-8, max_iter=300)
    best = GaussianMixture(5, tol=1e-8, max_iter=300, n_init=5, random_state=0).fit(x)
    assert float(km.log_likelihood) >= best.score(x) - 0.01


def test_danger_functions_take_planar_mixtures_only(rng):
    x = _blobs_nd(rng, 3, n=500)
    g3 = hd.fit_gmm(x, 2, tol=0.0, max_iter=5).gmm
    match = (
        r"need a mixture over human-frame positions \(means of shape \(K, 2\)\), "
        r"got means of shape \(2, 3\)"
    )
    for call in (
        lambda: hd.danger_index(g3, jnp.zeros(2)),
        lambda: hd.path_danger_index(g3, jnp.zeros(2), jnp.ones(2)),
        lambda: hd.path_danger_index(hd.GMR(g3), jnp.zeros(2), jnp.ones(2)),
        lambda: hd.edge_costs(g3, np.zeros((3, 2)), np.ones((3, 2)), np.zeros((1, 3))),
        lambda: hd.region_polygon(hd.GMR(g3), 4.0),
    ):
        with pytest.raises(ValueError, match=match):
            call()


@FIXED_ITERATIONS
def test_em_from_explicit_parameters(rng):
    x = _blobs(rng, 1500)
    sk = GaussianMixture(3, tol=0, max_iter=1, random_state=1).fit(x)  # any starting point
    init = hd.GMMInit(sk.weights_, sk.means_, sk.covariances_)
    sk2 = GaussianMixture(
        3,
        tol=0,
        max_iter=25,
        weights_init=sk.weights_,
        means_init=sk.means_,
        precisions_init=np.linalg.inv(sk.covariances_),
    ).fit(x)
    res = hd.fit_gmm(x, 3, init=init, tol=0.0, max_iter=25)
    assert float(res.log_likelihood) == pytest.approx(sk2.score(x), abs=1e-9)


def test_log_likelihood_never_decreases(rng):
    x = _blobs(rng, 2000)
    res = hd.fit_gmm(x, 5, tol=0.0, max_iter=60, reg_covar=0.0, key=jax.random.PRNGKey(3))
    h = np.asarray(res.history)
    assert np.all(np.diff(h) >= -1e-12 * np.abs(h[1:]))
    assert float(res.log_likelihood) >= h[-1] - 1e-12


def test_kmeans_init_is_competitive_with_sklearn(rng):
    x = _blobs(rng, 2000)
    res = hd.fit_gmm(x, 4, tol=1e-8, max_iter=300)
    sk = GaussianMixture(4, tol=1e-8, max_iter=300, n_init=5, random_state=0).fit(x)
    assert bool(res.converged)
    assert float(res.log_likelihood) >= sk.score(x) - 0.01


def test_float32_fit(rng):
    x = _blobs(rng, 2000).astype(np.float32)  # 100 m from the origin: centred moments matter
    labels = KMeans(n_clusters=4, n_init=1, random_state=0).fit(x.astype(np.float64)).labels_
    res = hd.fit_gmm(x, 4, tol=0.0, max_iter=50, init=jnp.asarray(labels))
    assert res.gmm.means.dtype == jnp.float32
    assert np.isfinite(float(res.log_likelihood))
    res64 = hd.fit_gmm(x.astype(np.float64), 4, tol=0.0, max_iter=50, init=jnp.asarray(labels))
    assert float(res.log_likelihood) == pytest.approx(float(res64.log_likelihood), abs=1e-3)


def test_tolerance_stops_early_and_reports_convergence(rng):
    x = _blobs(rng, 1500)
    res = hd.fit_gmm(x, 4, tol=1e-3, max_iter=200)
    assert bool(res.converged) and int(res.n_iter) < 200
    res2 = hd.fit_gmm(x, 4, tol=0.0, max_iter=7)
    assert not bool(res2.converged) and int(res2.n_iter) == 7


def test_refit_with_new_values_does_not_recompile(rng):
    x = _blobs(rng, 1000)
    hd.fit_gmm(x, 3, tol=0.0, max_iter=10)
    with count_compilations() as n:
        hd.fit_gmm(x + 1.0, 3, tol=0.0, max_iter=10, key=jax.random.PRNGKey(7))
        hd.fit_gmm(x * 2.0, 3, tol=1e-4, max_iter=10, reg_covar=1e-5)
    assert n() == 0


def test_bic_prefers_the_true_number_of_components(rng):
    x = _blobs(rng, 3000)
    bics = [float(hd.fit_gmm(x, k, tol=1e-6, max_iter=300).bic(x)) for k in (1, 2, 4, 8)]
    sk = [GaussianMixture(k, random_state=0, tol=1e-6).fit(x).bic(x) for k in (1, 2, 4, 8)]
    assert int(np.argmin(bics)) == int(np.argmin(sk)) == 2


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_components=20), "larger than the number of points"),
        (dict(n_components=0), "n_components must be a positive integer"),
        (dict(xi=np.zeros(10)), r"xi must have shape \(n, d\), got \(10,\)"),
        (
            dict(init=hd.GMMInit(np.ones(2) / 2, np.zeros((2, 3)), np.stack([np.eye(3)] * 2))),
            "init has means of dimension 3, xi has d=2",
        ),
        (dict(xi=np.r_[np.zeros((9, 2)), [[np.nan, 0]]]), "xi must be finite"),
        (dict(reg_covar=-1.0), "reg_covar must be >= 0"),
        (dict(init=np.full(10, 5)), r"init labels must lie in \[0, 2\)"),
        (dict(init="random"), "init must be"),
    ],
)
def test_fit_gmm_bad_input(kwargs, match):
    args = dict(xi=np.random.default_rng(0).normal(size=(10, 2)), n_components=2)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        hd.fit_gmm(**args)
