"""The ETH/UCY leave-one-out benchmark: estimators against independent references, the committed
fits and results reproduced, the linear baseline by the standard protocol."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats
from scipy.stats import gaussian_kde

import hrdanger as hd
from hrdanger import modelio
from hrdanger.datasets import benchmark as B
from hrdanger.datasets import fit
from hrdanger.datasets.preprocess import CLASS_NAMES, class_observations, training_paths

REPO = Path(__file__).resolve().parents[3]
RESULTS = REPO / "docs" / "results"
COMMITTED = REPO / "data" / "models" / "eth-ucy"


def test_kde_matches_scipy(rng):
    # scipy.stats.gaussian_kde (Scott's rule) is the estimator Trajectron++ evaluates with.
    samples = rng.normal(size=(3, 500, 2)) * [0.3, 1.2] + [1.0, -2.0]
    samples[1] = samples[1] @ np.array([[1.0, 0.6], [0.0, 0.8]])
    x = rng.normal(size=(3, 2)) + [1.0, -2.0]
    ours = np.asarray(B.kde_log_pdf(jnp.asarray(samples), jnp.asarray(x), floor=-np.inf))
    ref = [gaussian_kde(samples[i].T).logpdf(x[i][:, None])[0] for i in range(3)]
    np.testing.assert_allclose(ours, ref, rtol=1e-10)
    far = np.asarray(B.kde_log_pdf(jnp.asarray(samples[:1]), jnp.asarray([[50.0, 50.0]])))
    assert far[0] == B.KDE_LOG_PDF_FLOOR


def test_linear_baseline_is_a_least_squares_line(rng):
    obs = rng.normal(size=(4, 8, 2)).cumsum(axis=1)
    pred = B.linear_fit_prediction(obs, 12)
    k = np.arange(8)
    for w in range(4):
        for d in range(2):
            coef = np.polyfit(k, obs[w, :, d], 1)
            np.testing.assert_allclose(
                pred[w, :, d], np.polyval(coef, np.arange(8, 20)), atol=1e-12
            )


def test_lateral_mode_is_the_argmax_of_the_density():
    g = hd.GMM(
        weights=jnp.array([0.5, 0.3, 0.2]),
        means=jnp.array([[1.0, 0.0], [2.5, 0.9], [3.0, -0.8]]),
        covs=jnp.array(
            [[[0.4, 0.02], [0.02, 0.05]], [[0.5, 0.15], [0.15, 0.12]], [[0.3, -0.1], [-0.1, 0.09]]]
        ),
    )
    p_ln = jnp.array([0.5, 2.0, 2.7, 4.0])
    mode = np.asarray(B._lateral_mode(g, p_ln))
    grid = np.linspace(-4, 4, 400001)
    dens = np.asarray(hd.GMR(g).log_pdf(grid[None, :], p_ln[:, None]))
    np.testing.assert_allclose(mode, grid[np.argmax(dens, axis=1)], atol=5e-5)


def test_anchors_are_read_from_source_md(ethucy_dir):
    anchors = B.published_anchors(ethucy_dir.parent)
    assert anchors["linear (Social GAN paper)"]["hotel"] == "0.39 / 0.72"
    assert anchors["Trajectron++ (dynamics integration) KDE NLL, nats"]["hotel"] == "-1.94"


# ---- the committed fits ----------------------------------------------------------------------


def test_split_models_load():
    paper = hd.load_models()
    for s in modelio.BENCHMARK_SPLITS:
        m = hd.load_models(split=s)
        assert set(m) == set(paper)
        assert (
            isinstance(m["sm_timed"], hd.TimedStochasticModel) and float(m["sm_timed"].sigma_v) > 0
        )
        assert modelio.load_summary(split=s)["data"]["test_scene"] == s
    assert float(hd.load_models(split="hotel")["sm_calibrated"].v_ln) != float(
        paper["sm_calibrated"].v_ln
    )
    with pytest.raises(ValueError, match="^split must be one of eth, hotel"):
        hd.load_models(split="zara3")


@pytest.mark.slow
def test_refit_reproduces_a_committed_split(ethucy_dir):
    """The class GMMs of one leave-one-out split at their committed K (and seeds), from the
    benchmark's training files; and the SM calibration."""
    scene = "univ"  # the smallest training set (BIWI and Zara)
    summary = modelio.load_summary(split=scene)
    committed = modelio.load_models(split=scene)
    tracks = B.split_tracks(scene, "train", ethucy_dir.parent)
    tp = training_paths(tracks)
    assert tp.counts() == summary["data"]["class_counts"]
    obs = class_observations(tp)
    for c in CLASS_NAMES:
        k = summary["components"][c]
        table = summary["bic"][c]
        seed = table["seed"][table["K"].index(k)]
        r, _ = fit.fit_class_gmm(obs[c], k, n_init=1, seed=seed)
        g = committed[f"gmm_{c}"]
        np.testing.assert_allclose(np.asarray(r.gmm.weights), np.asarray(g.weights), rtol=1e-6)
        np.testing.assert_allclose(np.asarray(r.gmm.means), np.asarray(g.means), atol=1e-6)
        np.testing.assert_allclose(np.asarray(r.gmm.covs), np.asarray(g.covs), atol=1e-6)


# ---- the committed results -------------------------------------------------------------------


@pytest.fixture(scope="module")
def results():
    return json.loads((RESULTS / "eth-ucy.json").read_text())


def test_markdown_is_rendered_from_the_json(results):
    assert B.to_markdown(results) == (RESULTS / "eth-ucy.md").read_text()


def _windows_by_protocol(path):
    """Windows of 20 consecutive annotations of one person (frames 10 apart), from the raw file
    with NumPy only: the Social GAN protocol."""
    rows = np.loadtxt(path)
    out = []
    for pid in np.unique(rows[:, 1]):
        tr = rows[rows[:, 1] == pid]
        tr = tr[np.argsort(tr[:, 0])]
        for j in range(len(tr) - 19):
            if np.all(np.diff(tr[j : j + 20, 0]) == 10):
                out.append(tr[j : j + 20, 2:4])
    return np.asarray(out)


def test_linear_baseline_on_hotel_by_the_standard_protocol(results, ethucy_dir):
    w = _windows_by_protocol(ethucy_dir / "hotel" / "test" / "biwi_hotel.txt")
    assert len(w) == results["scenes"]["hotel"]["n_windows"]
    k = np.arange(8)
    err = []
    for win in w:
        pred = np.stack(
            [np.polyval(np.polyfit(k, win[:8, d], 1), np.arange(8, 20)) for d in (0, 1)], -1
        )
        err.append(np.linalg.norm(pred - win[8:], axis=-1))
    err = np.asarray(err)
    ade, fde = err.mean(), err[:, -1].mean()
    np.testing.assert_allclose(
        results["scenes"]["hotel"]["ade_fde"]["linear"], [ade, fde], rtol=1e-9
    )


def test_evaluation_resumes_from_an_earlier_result(results, ethucy_dir, monkeypatch):
    # a scene held by an earlier result under the same protocol is kept, not recomputed
    res = B.evaluate_benchmark(ethucy_dir.parent, scenes=("hotel",), previous=results)
    assert res["scenes"]["hotel"] == results["scenes"]["hotel"]
    assert res["average"]["ade_fde"] == {
        k: list(v) for k, v in results["scenes"]["hotel"]["ade_fde"].items()
    }
    # every write during a run holds every finished scene, the kept ones included: a run
    # stopped while it computes a scene loses that scene only
    computed = []

    def fake(scene, *args, **kw):
        computed.append(scene)
        return results["scenes"]["hotel"]

    monkeypatch.setattr(B, "evaluate_scene", fake)
    writes = []
    earlier = {**results, "scenes": {"hotel": results["scenes"]["hotel"]}}
    B.evaluate_benchmark(
        ethucy_dir.parent,
        scenes=("eth", "hotel", "zara1"),
        previous=earlier,
        on_scene=lambda r: writes.append(list(r["scenes"])),
    )
    assert computed == ["eth", "zara1"]
    assert writes == [["eth", "hotel"], ["eth", "hotel", "zara1"]]


def test_mixture_samples_follow_the_conditional_density():
    # with no longitudinal spread every sample is at p_ln = v t; its lateral coordinate must
    # follow the GMR's conditional mixture there (Kolmogorov-Smirnov against its exact CDF)
    g = hd.GMM(
        weights=jnp.array([0.5, 0.3, 0.2]),
        means=jnp.array([[1.0, 0.0], [2.5, 0.9], [3.0, -0.8]]),
        covs=jnp.array(
            [[[0.4, 0.02], [0.02, 0.05]], [[0.5, 0.15], [0.15, 0.12]], [[0.3, -0.1], [-0.1, 0.09]]]
        ),
    )
    v, t = jnp.array([1.0]), jnp.array([2.5])
    hf = np.asarray(B._sample_hf(hd.GMR(g), jax.random.PRNGKey(3), v, t, 0.0, 20000))
    assert np.all(hf[..., 0] == 2.5)
    beta, mean, var = (np.asarray(x) for x in hd.GMR(g).conditional(jnp.asarray(2.5)))

    def cdf(y):
        return np.sum(beta * stats.norm.cdf(np.asarray(y)[:, None], mean, np.sqrt(var)), axis=-1)

    assert stats.kstest(hf[0, 0, :, 1], cdf).pvalue > 1e-3
