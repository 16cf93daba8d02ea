"""The committed model files and their reading and writing (method §3, §4): no dataset needed."""

from __future__ import annotations

import filecmp
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd
from hrdanger import modelio
from hrdanger.modelio import CLASS_NAMES

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "data" / "models"


@pytest.fixture(scope="module")
def summary():
    return modelio.load_summary(COMMITTED)


def test_committed_copies_identical_and_loadable():
    # one committed copy: the package's data/models is the top-level one, through a link
    assert modelio.package_models_dir().resolve() == COMMITTED.resolve()
    for name in modelio.MODEL_FILES:
        assert filecmp.cmp(COMMITTED / name, modelio.package_models_dir() / name, shallow=False)
    m = hd.load_models()
    assert set(m) == {
        "sm_paper",
        "sm_calibrated",
        "sm_timed",
        "gmm",
        "gmr",
        *(f"gmm_{c}" for c in CLASS_NAMES),
        *(f"gmr_{c}" for c in CLASS_NAMES),
    }
    assert isinstance(m["sm_paper"], hd.StochasticModel)
    assert float(m["sm_paper"].v_ln) == 1.2 and float(m["sm_paper"].sigma2_lt) == 0.5
    assert isinstance(m["gmr"], hd.MixtureGMR) and isinstance(m["gmm"], hd.GMM)
    # the timed SM: the calibrated SM with the core spread of its longitudinal positions
    assert m["sm_timed"].sm == m["sm_calibrated"]
    fitted = modelio.load_summary()["calibration"]["fitted"]
    assert float(m["sm_timed"].sigma_v) == fitted["s_ln"]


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
