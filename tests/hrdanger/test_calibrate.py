"""SM calibration (method §6): the robust likelihood, parameter recovery, and the Hotel criteria."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from scipy import optimize, stats

import hrdanger as hd
from hrdanger import modelio
from hrdanger import reference as ref
from hrdanger.calibrate import (
    band_coverage,
    calibrate_cv_scale,
    calibrate_sm,
    robust_log_pdf,
    timed_box_coverage,
)
from hrdanger.datasets import load_biwi
from hrdanger.datasets.fit import EVAL_HORIZONS, calibration_windows


def test_robust_log_pdf_matches_scipy():
    x = np.linspace(-30, 30, 121)
    var, pi, kappa = 0.3, 0.04, 250.0
    ref = np.log(
        (1 - pi) * stats.norm.pdf(x, 0, np.sqrt(var))
        + pi * stats.norm.pdf(x, 0, np.sqrt(kappa * var))
    )
    np.testing.assert_allclose(np.asarray(robust_log_pdf(x, var, pi, kappa)), ref, rtol=1e-12)
    # Far in the tails the log domain keeps a finite value where the pdf underflows.
    assert np.isfinite(float(robust_log_pdf(1e3, 1e-4, 1e-3, 2.0)))


def _synthetic(rng, sm, n, horizons, pi=0.03, kappa=400.0, s_ln=0.2):
    h = np.broadcast_to(horizons, (n, len(horizons)))
    p_ln = sm.v_ln * h + s_ln * h * rng.standard_normal(h.shape)
    var = np.asarray(sm.lateral_variance(p_ln))
    scale = np.where(rng.random(h.shape) < pi, np.sqrt(kappa), 1.0)
    p_lt = np.sqrt(var) * scale * rng.standard_normal(h.shape)
    return np.stack([p_ln, p_lt], -1)


def _nll_scipy(theta, p, horizons, dt, var_min):
    """The robust likelihood of the module docstring written with SciPy's normal densities and
    the NumPy reference's lateral variance: the negative log-likelihood summed over the points,
    ``theta = (v_ln, sigma2_lt, sigma2_v0, pi, kappa, s_ln, pi_ln, kappa_ln)``."""
    v, s2, s2v0, pi, kappa, s_ln, pi_ln, kappa_ln = theta
    p_ln, p_lt = p[..., 0], p[..., 1]
    h = np.broadcast_to(horizons, p_ln.shape)
    ahead = p_ln > 1e-9

    def log_mix(x, var, w, ratio):
        core, wide = stats.norm.pdf(x, 0, np.sqrt(var)), stats.norm.pdf(x, 0, np.sqrt(ratio * var))
        return np.log((1 - w) * core + w * wide)

    var_lt = ref.sm_variance(np.where(ahead, p_ln, 1.0), v, dt, s2, var_min, s2v0)
    lat = np.where(ahead, log_mix(p_lt, var_lt, pi, kappa), 0.0)
    return -np.sum(lat + log_mix(p_ln - v * h, (s_ln * h) ** 2, pi_ln, kappa_ln))


def _hessian(f, x, idx, rel=1e-4):
    """Central-difference Hessian of ``f`` at ``x`` in the coordinates ``idx``, steps
    ``rel |x_i|``."""
    step = rel * np.abs(x)

    def at(i, di, j, dj):
        y = x.copy()
        y[i] += di
        y[j] += dj
        return f(y)

    out = np.zeros((len(idx), len(idx)))
    for a, i in enumerate(idx):
        for b, j in enumerate(idx[a:], start=a):
            hi, hj = step[i], step[j]
            d2 = at(i, hi, j, hj) - at(i, hi, j, -hj) - at(i, -hi, j, hj) + at(i, -hi, j, -hj)
            out[a, b] = out[b, a] = d2 / (4 * hi * hj)
    return out


def test_calibration_recovers_generating_parameters():
    """Data drawn from a known SM + outliers. The fit is the maximum of the likelihood written
    independently with SciPy (the same value at the fit, and SciPy's BFGS started there finds
    nothing lower), and it recovers the generating values within three standard errors, from
    the inverse Hessian of that likelihood (``sigma2_lt`` is the least identified: its
    standard error is about a fifth of its value with 2,000 windows)."""
    rng = np.random.default_rng(3)
    truth = hd.StochasticModel(v_ln=1.35, sigma2_lt=0.05, sigma2_v0=0.03)
    horizons = 0.5 * np.arange(1, 9)
    p = _synthetic(rng, truth, 2000, horizons)
    r = calibrate_sm(p, horizons)
    assert r.grad_norm < 1e-4
    fit = np.array(
        [float(r.model.v_ln), float(r.model.sigma2_lt), float(r.model.sigma2_v0)]
        + [r.outlier_weight, r.outlier_ratio, r.s_ln, r.outlier_weight_ln, r.outlier_ratio_ln]
    )
    dt, var_min = float(r.model.dt), float(r.model.var_min)
    nll = lambda th: _nll_scipy(th, p, horizons, dt, var_min)  # noqa: E731
    assert r.nll == pytest.approx(nll(fit) / p[..., 0].size, rel=1e-12)

    def unconstrained(th):  # logs and logits, as the fit's own parameters
        logit = lambda w: np.log(w / (1 - w))  # noqa: E731
        v, s2, s2v0, pi, kappa, s_ln, pi_ln, kappa_ln = th
        return np.r_[np.log([v, s2, s2v0]), logit(pi), np.log(kappa - 1), np.log(s_ln),
                     logit(pi_ln), np.log(kappa_ln - 1)]  # fmt: skip

    def constrained(u):
        sig = lambda z: 1 / (1 + np.exp(-z))  # noqa: E731
        return np.r_[np.exp(u[:3]), sig(u[3]), 1 + np.exp(u[4]), np.exp(u[5]), sig(u[6]),
                     1 + np.exp(u[7])]  # fmt: skip

    polish = optimize.minimize(lambda u: nll(constrained(u)), unconstrained(fit), method="BFGS")
    assert polish.fun >= nll(fit) - 1e-9 * p[..., 0].size  # the mean lower by 1e-9 at most
    # (v_ln, sigma2_lt, sigma2_v0, pi, kappa, s_ln): the longitudinal outlier share is 0 in
    # the data, on the boundary, where the Hessian says nothing
    se = np.sqrt(np.diag(np.linalg.inv(_hessian(nll, fit, range(6)))))
    z = (fit[:6] - [1.35, 0.05, 0.03, 0.03, 400.0, 0.2]) / se
    assert np.all(np.abs(z) < 3), z
    assert se[1] / 0.05 > 0.1  # the weakly identified one, as the docstring says
    # The loss never ends above where it started, and the history is finite.
    assert np.all(np.isfinite(r.history)) and r.history[-1] <= r.history[0]
    # A plain Gaussian ML fit (no outlier component) of the same data is far wider: the reason
    # for the robust likelihood. Its variance at the 4 s position, in closed form over the
    # points, is the mean of p_lt^2 / g(p_ln) times g, with g the generating variance shape.
    g = np.asarray(truth.lateral_variance(p[..., 0]))
    inflation = np.mean(p[..., 1] ** 2 / g)
    assert inflation > 5
    ratio = float(r.model.lateral_variance(5.4)) / float(truth.lateral_variance(5.4))
    assert 0.8 < ratio < 1.25


def test_a_person_standing_still_counts_as_behind_whatever_the_rounding():
    # p_ln of rounding size (a person at their observed position) is p_ln = 0 whatever its
    # sign: the fit does not depend on which side of 0 the processor's arithmetic put it
    rng = np.random.default_rng(5)
    horizons = 0.5 * np.arange(1, 5)
    p = _synthetic(rng, hd.StochasticModel(v_ln=1.3, sigma2_lt=0.05, sigma2_v0=0.03), 60, horizons)
    p[:3, 0, 0] = 0.0
    q = p.copy()
    q[:3, 0, 0] = [1e-15, -1e-15, 3e-13]
    kw = dict(adam_steps=200, lbfgs_steps=10)
    a, b = calibrate_sm(p, horizons, **kw), calibrate_sm(q, horizons, **kw)
    assert a.n_behind == b.n_behind >= 3
    # equal to the longitudinal term's 1e-15 change (one point on the other side moves the
    # lateral fit by 1e-3: sigma2_lt 0.0880 against 0.0873)
    for x, y in (
        (a.nll, b.nll),
        (a.model.sigma2_lt, b.model.sigma2_lt),
        (a.model.v_ln, b.model.v_ln),
    ):
        np.testing.assert_allclose(float(x), float(y), rtol=1e-9)


def test_calibrate_cv_scale_recovers_linear_spread():
    rng = np.random.default_rng(4)
    h = np.array([0.5, 1.0, 2.0, 4.0])
    e = 0.15 * h * rng.standard_normal((4000, 4))
    e[:100] *= 20.0  # outliers
    c, pi, _ = calibrate_cv_scale(e, h)
    np.testing.assert_allclose(c, 0.15, rtol=0.05)
    assert 0.01 < pi < 0.05


def test_band_coverage_hand_worked():
    sm = hd.StochasticModel(sigma2_v0=0.04)  # sigma(p_ln) is dominated by 0.2 p_ln / 1.2
    p_ln = np.full((4, 1), 2.4)
    sd = float(np.sqrt(sm.lateral_variance(2.4)))
    p_lt = np.array([[0.0], [2.9 * sd], [-3.1 * sd], [3.0 * sd - 1e-9]])
    cov, half = band_coverage(sm, np.stack([p_ln, p_lt], -1))
    np.testing.assert_allclose(cov, [0.75])
    np.testing.assert_allclose(half, [3 * sd])
    # Behind the person the SM has no band: a miss.
    cov, _ = band_coverage(sm, np.array([[[-0.1, 0.0]]]))
    np.testing.assert_allclose(cov, [0.0])
    # GMR: the band is around the conditional mean.
    gmm = hd.GMM(
        weights=jnp.array([1.0]),
        means=jnp.array([[2.0, 1.0]]),
        covs=jnp.array([[[1.0, 0.0], [0.0, 0.25]]]),
    )
    cov, half = band_coverage(hd.GMR(gmm), np.array([[[2.0, 1.0 + 1.4]], [[2.0, 1.0 + 1.6]]]))
    np.testing.assert_allclose(cov, [0.5])
    np.testing.assert_allclose(half, [1.5])


def test_calibrate_sm_bad_input():
    h = np.array([1.0, 2.0])
    with pytest.raises(ValueError, match="shape"):
        calibrate_sm(np.zeros((20, 3, 2)), h)
    bad = np.ones((20, 2, 2))
    bad[3, 1, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        calibrate_sm(bad, h)
    with pytest.raises(ValueError, match="at least 10"):
        calibrate_sm(np.ones((3, 2, 2)), h)
    with pytest.raises(ValueError, match="horizons must be > 0"):
        calibrate_sm(np.ones((20, 2, 2)), np.array([0.0, 1.0]))


# ---- the real dataset ----------------------------------------------------------------------


@pytest.mark.biwi
def test_committed_calibration_meets_the_hotel_criteria(biwi_dir):
    """Held-out Hotel: coverage >= 95% at 1-4 s, median half-width <= 1.2 m (1 s), 4.5 m (4 s)."""
    m = modelio.load_models()
    w = calibration_windows(load_biwi("hotel", biwi_dir), horizons=EVAL_HORIZONS)
    assert len(w) > 300
    cov, half = band_coverage(m["sm_calibrated"], w.future_hf)
    assert np.all(cov >= 0.95), cov
    assert half[0] <= 1.2 and half[-1] <= 4.5, half
    # The paper's SM under-covers at 1 s (heading noise): what the calibration fixes.
    cov_paper, _ = band_coverage(m["sm_paper"], w.future_hf)
    assert cov_paper[0] < 0.9
    # Not needlessly wide: the band is at most twice the observed 99th percentile of |p_lt|.
    assert np.all(half <= 2 * np.percentile(np.abs(w.future_hf[..., 1]), 99, axis=0))
    # The data ask for an initial lateral-velocity variance (heading error): sigma2_v0 > 0.
    assert float(m["sm_calibrated"].sigma2_v0) > 0.01
    assert 1.2 < float(m["sm_calibrated"].v_ln) < 1.6


def test_timed_box_coverage_hand_worked():
    """sigma_v = 0.2 m/s, v_ln = 1 m/s, sigma2_v0 = 0.01 (lateral sd 0.1 h): at h = 2 s the box is
    |p_ln - 2| <= 1.2 m, |p_lt| <= 0.6 m. Four windows: inside, out along, out across, on the
    corner (inside: the limits count)."""
    model = hd.TimedStochasticModel(
        hd.StochasticModel(v_ln=1.0, sigma2_lt=1e-12, sigma2_v0=0.01), sigma_v=0.2
    )
    p = np.array([[[2.5, 0.1]], [[3.3, 0.0]], [[2.0, -0.7]], [[0.8 + 1e-9, 0.6 - 1e-9]]])
    cov, half_ln, half_lt = timed_box_coverage(model, p, [2.0])
    assert half_ln[0] == pytest.approx(1.2, rel=1e-12)
    # the sigma2_lt term adds 1e-12 dt^4 (k - 1) k (2k - 1) / 6 = 2.5e-13 (k = 20) to the 0.04
    # of the variance: 3e-12 of the half-size
    assert half_lt[0] == pytest.approx(0.6, rel=1e-11)
    assert half_lt[0] == pytest.approx(
        3 * np.sqrt(0.04 + 1e-12 * 1e-4 * 19 * 20 * 39 / 6), rel=1e-14
    )
    assert cov.tolist() == [0.5]
