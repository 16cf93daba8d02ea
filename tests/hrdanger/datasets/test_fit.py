"""Fitting the GMM/GMR models on ETH (method §3, §4, §13): the command line and the refit."""

from __future__ import annotations

import json
import types
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd
from hrdanger import modelio
from hrdanger.calibrate import calibrate_sm
from hrdanger.datasets import fit, load_biwi
from hrdanger.datasets.preprocess import CLASS_NAMES, class_observations, training_paths

REPO = Path(__file__).resolve().parents[3]
COMMITTED = REPO / "data" / "models"


@pytest.fixture(scope="module")
def eth_obs(biwi_dir):
    tp = training_paths(load_biwi("eth", biwi_dir))
    return tp, class_observations(tp)


@pytest.fixture(scope="module")
def summary():
    return modelio.load_summary(COMMITTED)


# ---- the command line, no dataset needed -----------------------------------------------------


def test_main_writes_only_to_out(tmp_path, monkeypatch, capsys):
    """The command line's file handling, with the (minutes-long) fit replaced by a stub: the
    files go to ``--out`` (by default ``data/models`` under the working directory), never into
    the installed package."""
    g = hd.GMM(weights=jnp.array([1.0]), means=jnp.zeros((1, 2)), covs=jnp.eye(2)[None])
    parts = {
        "sm_paper": hd.StochasticModel(),
        "sm_calibrated": hd.StochasticModel(v_ln=1.4),
        "class_gmms": {c: g for c in CLASS_NAMES},
        "counts": {"S": 1, "R": 2, "L": 3},
        "calibration": types.SimpleNamespace(s_ln=0.25),  # the calibrated SM's speed spread
    }
    seen = {}

    def stub(root, **kw):
        seen.update(kw, root=root)
        return parts, {"stub": True}

    monkeypatch.setattr(fit, "fit_models", stub)
    # a write into the package would land here, not in the committed copy behind the link
    monkeypatch.setattr(modelio, "package_models_dir", lambda: tmp_path / "pkg")
    out = tmp_path / "out"
    assert fit.main(["--data-dir", "D", "--out", str(out), "--k-max", "3", "--quiet"]) == 0
    assert seen["root"] == "D" and seen["k_max"] == 3 and seen["n_init"] == 3
    assert float(modelio.load_models(out)["sm_calibrated"].v_ln) == 1.4
    assert float(modelio.load_models(out)["sm_timed"].sigma_v) == 0.25
    assert capsys.readouterr().out.split() == [str(out / n) for n in modelio.MODEL_FILES]
    assert not (tmp_path / "pkg").exists()
    assert fit.main(["--out", str(tmp_path / "o2"), "--quiet"]) == 0
    assert not (tmp_path / "pkg").exists() and (tmp_path / "o2" / "summary.json").is_file()
    monkeypatch.chdir(tmp_path / "o2")
    assert fit.main(["--quiet"]) == 0
    assert (tmp_path / "o2" / "data" / "models" / "summary.json").is_file()
    assert not (tmp_path / "pkg").exists()


def test_main_rejects_a_missing_data_dir(tmp_path, capsys):
    assert fit.main(["--data-dir", str(tmp_path / "nowhere"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        fit.main(["--help"])
    assert e.value.code == 0


# ---- the real dataset ----------------------------------------------------------------------


@pytest.mark.biwi
def test_em_reaches_sklearn_from_its_kmeans_init(eth_obs):
    from sklearn.cluster import KMeans
    from sklearn.mixture import GaussianMixture

    _, obs = eth_obs
    for c, k in (("R", 4), ("L", 5)):
        xi = obs[c]
        # scikit-learn's own initialisation: KMeans(n_init=1) labels with the same random state.
        labels = KMeans(n_clusters=k, n_init=1, random_state=0).fit(xi).labels_
        sk = GaussianMixture(k, tol=0.0, max_iter=100, random_state=0, init_params="kmeans")
        with pytest.warns(UserWarning):  # tol=0 never "converges"
            sk.fit(xi)
        ours = hd.fit_gmm(xi, k, init=jnp.asarray(labels), tol=0.0, max_iter=100)
        assert int(ours.n_iter) == sk.n_iter_ == 100
        np.testing.assert_allclose(float(ours.log_likelihood), sk.score(xi), rtol=0, atol=1e-9)
        order = np.lexsort(np.asarray(ours.gmm.means).T[::-1])
        sk_order = np.lexsort(sk.means_.T[::-1])
        np.testing.assert_allclose(
            np.asarray(ours.gmm.means)[order], sk.means_[sk_order], rtol=0, atol=1e-6
        )


@pytest.mark.biwi
def test_refit_reproduces_committed_models(eth_obs, summary, biwi_dir):
    """Refit each class at its committed K (same seeds) and recalibrate the SM."""
    tp, obs = eth_obs
    committed = modelio.load_models(COMMITTED)
    assert tp.counts() == summary["data"]["class_counts"]
    for c in CLASS_NAMES:
        k = summary["components"][c]
        table = summary["bic"][c]
        seed = table["seed"][table["K"].index(k)]  # the winning k-means seed of the sweep
        r, _ = fit.fit_class_gmm(obs[c], k, n_init=1, seed=seed)
        g = committed[f"gmm_{c}"]
        np.testing.assert_allclose(np.asarray(r.gmm.weights), np.asarray(g.weights), rtol=1e-6)
        np.testing.assert_allclose(np.asarray(r.gmm.means), np.asarray(g.means), atol=1e-6)
        np.testing.assert_allclose(np.asarray(r.gmm.covs), np.asarray(g.covs), atol=1e-6)
        ll = table["log_likelihood"][table["K"].index(k)]
        np.testing.assert_allclose(float(r.log_likelihood), ll, rtol=1e-9)
    we = fit.calibration_windows(load_biwi("eth", biwi_dir))
    calib = calibrate_sm(we.future_hf, we.horizons)
    sm = committed["sm_calibrated"]
    np.testing.assert_allclose(float(calib.model.v_ln), float(sm.v_ln), rtol=1e-6)
    np.testing.assert_allclose(float(calib.model.sigma2_v0), float(sm.sigma2_v0), rtol=1e-6)
    # sigma2_lt sits at its lower bound (~0): compare what it predicts, not its digits.
    p_ln = jnp.linspace(0.1, 8.0, 50)
    np.testing.assert_allclose(
        np.asarray(calib.model.lateral_variance(p_ln)),
        np.asarray(sm.lateral_variance(p_ln)),
        rtol=1e-6,
    )


@pytest.mark.biwi
@pytest.mark.slow
def test_bic_curve_around_the_choice(eth_obs, summary):
    """The annotation-level BIC of K-1, K, K+1 reproduces the committed curve (class R)."""
    _, obs = eth_obs
    table = summary["bic"]["R"]
    k = table["best_K"]
    ks = [k - 1, k, k + 1]
    _, fresh = fit.bic_sweep(
        obs["R"],
        ks,
        **{n: fit.EM_SETTINGS[n] for n in ("n_init", "seed", "max_iter", "tol", "reg_covar")},
    )
    for i, kk in enumerate(ks):
        j = table["K"].index(kk)
        np.testing.assert_allclose(fresh["bic_eff"][i], table["bic_eff"][j], rtol=1e-9)
        np.testing.assert_allclose(fresh["bic"][i], table["bic"][j], rtol=1e-9)
    assert fresh["best_K"] == k
    # BIC_eff = -2 n_eff LL + (6K - 1) log n_eff with n_eff = n / 4 (0.1 s samples, 0.4 s data).
    n = table["n_points"]
    ll = np.asarray(table["log_likelihood"])
    kk = np.asarray(table["K"])
    np.testing.assert_allclose(
        table["bic_eff"], -2 * n / 4 * ll + (6 * kk - 1) * np.log(n / 4), rtol=1e-12
    )
    np.testing.assert_allclose(table["bic"], -2 * n * ll + (6 * kk - 1) * np.log(n), rtol=1e-12)
    json.dumps(fresh)  # the table is JSON-ready
