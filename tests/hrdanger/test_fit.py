"""Fitting the GMM/GMR models on ETH (SPEC §3, §4, §13) and the committed model files."""

from __future__ import annotations

import filecmp
import json
import shutil
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd
from hrdanger import fit, modelio
from hrdanger.calibrate import calibrate_sm
from hrdanger.datasets import load_biwi
from hrdanger.preprocess import CLASS_NAMES, class_observations, training_paths

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "data" / "models"


@pytest.fixture(scope="module")
def eth_obs(biwi_dir):
    tp = training_paths(load_biwi("eth", biwi_dir))
    return tp, class_observations(tp)


@pytest.fixture(scope="module")
def summary():
    return modelio.load_summary(COMMITTED)


# ---- committed files, no dataset needed ------------------------------------------------------


def test_committed_copies_identical_and_loadable():
    for name in modelio.MODEL_FILES:
        assert filecmp.cmp(COMMITTED / name, modelio.package_models_dir() / name, shallow=False)
    m = hd.load_models()
    assert set(m) == {
        "sm_paper",
        "sm_calibrated",
        "gmm",
        "gmr",
        *(f"gmm_{c}" for c in CLASS_NAMES),
        *(f"gmr_{c}" for c in CLASS_NAMES),
    }
    assert isinstance(m["sm_paper"], hd.StochasticModel)
    assert float(m["sm_paper"].v_ln) == 1.2 and float(m["sm_paper"].sigma2_lt) == 0.5
    assert isinstance(m["gmr"], hd.MixtureGMR) and isinstance(m["gmm"], hd.GMM)


def test_combined_models_follow_the_class_counts(summary):
    m = modelio.load_models()
    counts = np.array([summary["data"]["class_counts"][c] for c in CLASS_NAMES], float)
    share = counts / counts.sum()
    # eq. GMM_all_three: gamma_i = eta(i) n_c(i) / n.
    expect = np.concatenate(
        [np.asarray(m[f"gmm_{c}"].weights) * share[i] for i, c in enumerate(CLASS_NAMES)]
    )
    np.testing.assert_allclose(np.asarray(m["gmm"].weights), expect, rtol=1e-12)
    np.testing.assert_allclose(float(jnp.sum(m["gmm"].weights)), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(m["gmr"].class_weights), share, rtol=1e-12)
    # The class-weighted GMR density integrates to one over p_lt (a conditional density).
    p_lt = np.linspace(-15, 15, 60001)
    for p_ln in (0.5, 3.0, 6.0):
        dens = np.asarray(jax.jit(m["gmr"].pdf)(p_lt, p_ln))
        np.testing.assert_allclose(np.trapezoid(dens, p_lt), 1.0, rtol=1e-6)
    # The summary's components match the stored GMMs, and the BIC choice is its minimum.
    for c in CLASS_NAMES:
        table = summary["bic"][c]
        assert m[f"gmm_{c}"].n_components == summary["components"][c] == table["best_K"]
        assert table["bic_eff"][table["K"].index(table["best_K"])] == min(table["bic_eff"])


def test_save_load_roundtrip_and_deterministic_bytes(tmp_path):
    g = hd.GMM(
        weights=jnp.array([0.25, 0.75]),
        means=jnp.array([[1.0, 0.0], [3.0, -0.5]]),
        covs=jnp.array([[[1.0, 0.2], [0.2, 0.5]], [[2.0, -0.1], [-0.1, 0.3]]]),
    )
    kw = dict(
        sm_paper=hd.StochasticModel(),
        sm_calibrated=hd.StochasticModel(v_ln=1.4, sigma2_lt=0.01, sigma2_v0=0.04),
        class_gmms={c: g for c in CLASS_NAMES},
        counts={"S": 10, "R": 20, "L": 30},
        summary={"note": "test"},
    )
    modelio.save_models(tmp_path / "a", **kw)
    modelio.save_models(tmp_path / "b", **kw)
    for name in modelio.MODEL_FILES:
        assert filecmp.cmp(tmp_path / "a" / name, tmp_path / "b" / name, shallow=False)
    m = modelio.load_models(tmp_path / "a")
    assert float(m["sm_calibrated"].sigma2_v0) == 0.04
    np.testing.assert_array_equal(np.asarray(m["gmm_R"].covs), np.asarray(g.covs))
    np.testing.assert_allclose(np.asarray(m["gmm"].weights)[:2], [0.25 / 6, 0.75 / 6])
    assert modelio.load_summary(tmp_path / "a") == {"note": "test"}
    with pytest.raises(FileNotFoundError, match="models.npz missing"):
        modelio.load_models(tmp_path / "nothing")


def test_main_writes_output_and_package_copy(tmp_path, monkeypatch, capsys):
    """The command line's file handling, with the (minutes-long) fit replaced by a stub."""
    g = hd.GMM(weights=jnp.array([1.0]), means=jnp.zeros((1, 2)), covs=jnp.eye(2)[None])
    parts = {
        "sm_paper": hd.StochasticModel(),
        "sm_calibrated": hd.StochasticModel(v_ln=1.4),
        "class_gmms": {c: g for c in CLASS_NAMES},
        "counts": {"S": 1, "R": 2, "L": 3},
    }
    seen = {}

    def stub(root, **kw):
        seen.update(kw, root=root)
        return parts, {"stub": True}

    monkeypatch.setattr(fit, "fit_models", stub)
    monkeypatch.setattr(modelio, "package_models_dir", lambda: tmp_path / "pkg")
    out = tmp_path / "out"
    assert fit.main(["--data-dir", "D", "--out", str(out), "--k-max", "3", "--quiet"]) == 0
    assert seen["root"] == "D" and seen["k_max"] == 3 and seen["n_init"] == 3
    for name in modelio.MODEL_FILES:
        assert filecmp.cmp(out / name, tmp_path / "pkg" / name, shallow=False)
    assert float(modelio.load_models(out)["sm_calibrated"].v_ln) == 1.4
    assert str(out / "models.npz") in capsys.readouterr().out
    shutil.rmtree(tmp_path / "pkg")
    assert fit.main(["--out", str(tmp_path / "o2"), "--no-package-copy", "--quiet"]) == 0
    assert not (tmp_path / "pkg").exists() and (tmp_path / "o2" / "summary.json").is_file()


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


def test_gmr_matches_the_gmr_package():
    from gmr import GMM as RefGMM

    m = modelio.load_models()
    for key in ("gmm_S", "gmm_R", "gmm_L", "gmm"):
        g = m[key]
        ref = RefGMM(
            n_components=g.n_components,
            priors=np.asarray(g.weights),
            means=np.asarray(g.means),
            covariances=np.asarray(g.covs),
        )
        gmr = hd.GMR(g)
        for p_ln in (0.3, 2.0, 4.5, 7.0):
            cond = ref.condition([0], np.array([p_ln]))
            beta, mean, var = (np.asarray(a) for a in gmr.conditional(jnp.asarray(p_ln)))
            np.testing.assert_allclose(beta, cond.priors, rtol=0, atol=1e-9)
            np.testing.assert_allclose(mean, cond.means[:, 0], rtol=0, atol=1e-9)
            np.testing.assert_allclose(var, cond.covariances[:, 0, 0], rtol=0, atol=1e-9)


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
