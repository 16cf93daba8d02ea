"""Model evaluation on Hotel (method §6): metric helpers against references, and the real run."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import hrdanger as hd
from hrdanger import modelio, reference
from hrdanger.datasets import evaluate as ev
from hrdanger.datasets import load_biwi
from hrdanger.datasets.preprocess import prediction_windows


def test_row_labels_name_the_variance_once_in_one_parenthesis():
    assert ev.labelled("SM", None) == "SM"
    assert ev.labelled("GMR", "total") == "GMR (total variance)"
    assert ev.labelled("GMR", "calinon") == "GMR (Calinon variance)"
    assert ev.labelled("GMR (class-weighted)", "total") == "GMR (class-weighted, total variance)"


def test_points_in_convex_polygon_and_area_hand_worked():
    # Unit square, counter-clockwise, padded with repeated vertices as hd.future_region does.
    sq = np.array([[0, 0], [1, 0], [1, 0], [1, 1], [0, 1], [0, 1], [0, 1]], float)
    pts = np.array([[0.5, 0.5], [1.0, 0.5], [1.01, 0.5], [-0.2, 0.3], [0.0, 0.0], [0.5, 1.2]])
    np.testing.assert_array_equal(
        ev.points_in_convex_polygon(pts, sq), [True, True, False, False, True, False]
    )
    np.testing.assert_allclose(ev.polygon_area(sq), 1.0)
    tri = np.array([[0, 0], [4, 0], [0, 3]], float)
    np.testing.assert_allclose(ev.polygon_area(tri), 6.0)
    # Batched: one polygon per window, several points per window.
    polys = np.stack([sq, sq + [5, 0]])
    inside = ev.points_in_convex_polygon(np.array([[[0.5, 0.5]], [[0.5, 0.5]]]), polys)
    np.testing.assert_array_equal(inside, [[True], [False]])


def test_lateral_log_pdf_against_scipy():
    sm = hd.StochasticModel(v_ln=1.4, sigma2_lt=0.02, sigma2_v0=0.04)
    p_ln, p_lt = np.array([0.7, 2.0, 5.5]), np.array([0.1, -0.8, 2.5])
    var = np.asarray(sm.lateral_variance(p_ln))
    np.testing.assert_allclose(
        np.asarray(ev.lateral_log_pdf(sm, p_lt, p_ln)),
        stats.norm.logpdf(p_lt, 0, np.sqrt(var)),
        rtol=1e-12,
    )
    w = np.array([0.2, 0.5, 0.3])
    means = np.array([[1.0, 0.0], [3.0, 0.5], [5.0, -1.0]])
    covs = np.array(
        [[[0.5, 0.1], [0.1, 0.2]], [[1.0, 0.3], [0.3, 0.6]], [[2.0, -0.5], [-0.5, 1.0]]]
    )
    gmm = hd.GMM(weights=jnp.asarray(w), means=jnp.asarray(means), covs=jnp.asarray(covs))

    def cond_ref(p_lt, p_ln, w, means, covs):
        # f(p_lt | p_ln) = f(p_ln, p_lt) / f(p_ln), each from SciPy.
        joint = reference.gmm_pdf(w, means, covs, np.c_[p_ln, p_lt])
        marg = sum(
            wk * stats.norm.pdf(p_ln, m[0], np.sqrt(c[0, 0])) for wk, m, c in zip(w, means, covs)
        )
        return joint / marg

    ref = cond_ref(p_lt, p_ln, w, means, covs)
    np.testing.assert_allclose(np.exp(ev.lateral_log_pdf(gmm, p_lt, p_ln)), ref, rtol=1e-10)
    np.testing.assert_allclose(np.exp(ev.lateral_log_pdf(hd.GMR(gmm), p_lt, p_ln)), ref, rtol=1e-10)
    # Class-weighted mixture of two GMRs (method §4): sum_c w_c f_c(p_lt | p_ln).
    g2 = hd.GMM(
        weights=jnp.asarray([1.0]), means=jnp.asarray(means[:1]), covs=jnp.asarray(covs[:1])
    )
    mix = hd.combine_gmrs([hd.GMR(gmm), hd.GMR(g2)], jnp.asarray([30.0, 10.0]))
    ref_mix = 0.75 * ref + 0.25 * cond_ref(p_lt, p_ln, [1.0], means[:1], covs[:1])
    np.testing.assert_allclose(np.exp(ev.lateral_log_pdf(mix, p_lt, p_ln)), ref_mix, rtol=1e-10)
    # Far tails stay finite in the log domain.
    assert np.isfinite(float(ev.lateral_log_pdf(gmm, 60.0, 2.0)))


# ---- the real dataset ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def result(biwi_dir):
    m = modelio.load_models()
    return ev.evaluate(biwi_dir, m, modelio.load_summary()["calibration"]["fitted"])


@pytest.mark.biwi
def test_evaluation_numbers(result, biwi_dir):
    h = result["horizons_s"]
    assert h == [1.0, 2.0, 3.0, 4.0]
    for table in ("nll_mean", "nll_median", "band_coverage", "region_coverage"):
        for name, vals in result[table].items():
            assert len(vals) == 4 and np.all(np.isfinite(vals)), (table, name)
    for name in ev.MODEL_NAMES:
        assert name in result["nll_mean"] and name in result["band_coverage"]
    # The constant-velocity anchor reproduces the published Hotel numbers (0.32 / 0.61 m).
    ade, fde = result["ade_fde"]["all"]["CV"]["model_speed"]
    assert abs(ade - 0.32) / 0.32 < 0.1 and abs(fde - 0.61) / 0.61 < 0.1
    # An independent NumPy constant-velocity path along the 0.8 s velocity equals the SM's mean
    # path with the observed speed (the SM's mean is straight ahead).
    w = prediction_windows(load_biwi("hotel", biwi_dir))
    v = (w.observed[:, -1] - w.observed[:, -3]) / 0.8
    t = 0.4 * np.arange(1, 13)
    pred = w.observed[:, -1, None] + v[:, None] * t[:, None]
    err = np.linalg.norm(pred - w.future, axis=-1)
    np.testing.assert_allclose(
        result["ade_fde"]["all"]["SM paper"]["observed_speed"],
        [err.mean(), err[:, -1].mean()],
        rtol=1e-9,
    )
    # The calibrated SM covers >= 95% and its mean NLL beats the paper SM at every horizon.
    assert min(result["band_coverage"]["SM calibrated"]) >= 0.95
    assert all(
        a < b for a, b in zip(result["nll_mean"]["SM calibrated"], result["nll_mean"]["SM paper"])
    )
    assert result["n_windows_walking"] < result["n_windows_all"]


@pytest.mark.biwi
def test_markdown_and_main(result, biwi_dir, tmp_path, capsys):
    md = ev.to_markdown(result)
    for name in ev.MODEL_NAMES:
        assert f"| {name} |" in md
    assert "| model | 1 s | 2 s | 3 s | 4 s |" in md
    # every row built on a GMR summary variance names it, and the two variances differ
    reg = result["region_coverage"]
    for name in ("GMR", "GMM"):
        calinon, total = reg[f"{name} (Calinon variance)"], reg[f"{name} (total variance)"]
        assert f"| {name} (Calinon variance) |" in md and f"| {name} (total variance) |" in md
        assert min(t - c for c, t in zip(calinon, total)) > 0.2  # Calinon's band is narrower
        assert f"| {name} |" not in md.split("## Future position region")[1].split("##")[0]
    assert ev.main(["--data-dir", str(tmp_path / "missing"), "--out", "-"]) == 2
    assert "does not exist" in capsys.readouterr().err
