"""The motion models on the ETH/UCY leave-one-out benchmark (method §6).

``hrnav fit --benchmark eth-ucy`` and ``hrnav evaluate --benchmark eth-ucy`` (also
``python -m hrdanger.datasets.benchmark fit|evaluate``).

**Fit** (:func:`fit_split`), for each scene ``S`` of ``eth, hotel, univ, zara1, zara2``, on the
training files of ``S`` (the other four scenes' recordings), as :mod:`hrdanger.datasets.fit` does
on BIWI ETH: one training path per pedestrian and file (its first 4.8 s), classes by the final
lateral offset, one GMM per class with ``K`` by the annotation-level BIC, the combined GMM and
the class-weighted GMR, and the SM calibrated on the walking prediction windows (Gaussian core
plus outlier component; its longitudinal core spread is the timed SM's speed spread
``sigma_v``). The validation files give, for every ``K`` tried, the class GMMs' mean
log-likelihood of held-out paths (does BIC's choice generalise?) and the calibrated SM's band
coverage on held-out windows. Written to ``data/models/eth-ucy/<S>/`` (``hd.load_models(split=S)``).

**Evaluate** (:func:`evaluate_benchmark`) on the test files of each scene, with every window of
8 observed and 12 future annotations of one person (stride one annotation; the Social GAN /
Trajectron++ protocol, 0.4 s per step on the protocol's clock). The person's pose and speed come
from the observed steps only (causal): the last observed position, the heading and speed of the
mean velocity over the last two periods (0.8 s).

- **ADE / FDE** of each model's most likely path over the 12 steps, all windows: the SM's is
  the straight line at the observed speed (its mean and mode); the GMR's and the GMM's follow the
  mode of their lateral mixture at ``p_ln = v t`` (the most likely lateral position, found on a
  grid and refined); **CV** continues the last observed period's velocity; **linear** is the
  least-squares constant-velocity fit to the 8 observed positions, extrapolated (the "linear"
  row of the published tables).
- **NLL** of the true position at each of the 12 steps under each model's density at that time,
  exact, in nats. The models give a lateral density conditional on ``p_ln``; the longitudinal
  position at time ``t`` is ``N(v t, (c t)^2)`` (``v`` the observed speed, ``c`` fitted on the
  training windows with the robust likelihood, its core): ``-log N(p_ln; v t, (c t)^2) - log
  f(p_lt | p_ln)``. The SM's lateral variance is its ``sigma_p^2`` at time ``t``; the GMM's
  conditional is exact. CV: a Gaussian around its prediction with spreads ``c_ln t``, ``c_lt t``
  fitted the same way. The row "SM + outliers" uses the robust densities (core + outlier
  component on both axes).
- **KDE NLL** (Trajectron++'s): 2,000 samples of each model's position at each step, a Gaussian
  kernel density estimate with Scott's bandwidth (``scipy.stats.gaussian_kde``'s), its log
  density at the true position floored at -20, averaged over steps and windows.
- **3-sigma coverage** at 1-4 s of walking windows (>= 0.5 m/s): the lateral band at the true
  ``p_ln`` (as :mod:`hrdanger.datasets.evaluate`), and for the timed SM the 2-D box
  ``|p_ln - v_ln t| <= 3 sigma_v t``, ``|p_lt| <= 3 sigma_p(t)``.

Averages are the means of the five scenes' values, as the published tables give them. The
published anchors are read from the benchmark folder's ``SOURCE.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import logsumexp

from hrdanger import calibrate as cal
from hrdanger import modelio
from hrdanger.datasets.biwi import Track
from hrdanger.datasets.ethucy import BENCHMARK_PERIOD, load_benchmark
from hrdanger.datasets.fit import (
    CALIBRATION_HORIZONS,
    EM_SETTINGS,
    EVAL_HORIZONS,
    HEADING_LAG,
    WALKING_SPEED,
    bic_sweep,
)
from hrdanger.datasets.folders import BENCHMARK_SCENES, benchmark_dir
from hrdanger.datasets.preprocess import (
    PredictionWindows,
    class_observations,
    prediction_windows,
    training_paths,
)
from hrdanger.frames import from_human_frame, to_human_frame
from hrdanger.modelio import CLASS_NAMES
from hrdanger.models import StochasticModel, as_gmr, model_kind
from hrdanger.numerics import LOG_2PI

__all__ = [
    "BENCHMARK",
    "KDE_LOG_PDF_FLOOR",
    "KDE_SAMPLES",
    "MODEL_ROWS",
    "evaluate_benchmark",
    "fit_split",
    "kde_log_pdf",
    "linear_fit_prediction",
    "main",
    "published_anchors",
    "split_tracks",
    "to_markdown",
]

#: The benchmark's name on the command line.
BENCHMARK = "eth-ucy"
OBS_LEN, PRED_LEN = 8, 12
#: Samples per window and step for the KDE NLL (Trajectron++'s evaluation draws 2,000).
KDE_SAMPLES = 2000
#: Trajectron++ floors the KDE log density at -20 per step.
KDE_LOG_PDF_FLOOR = -20.0
#: Rows of the tables, in order; "linear" has no density.
MODEL_ROWS = ("SM", "GMR", "GMM", "CV", "linear")
DENSITY_ROWS = ("SM", "SM + outliers", "GMR", "GMM", "CV")


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def split_tracks(scene: str, split: str, data_dir=None) -> list[Track]:
    """Every track of one scene's split (all its files; ids are per file)."""
    return [tr for f in load_benchmark(scene, split, data_dir) for tr in f.tracks.values()]


def _windows(tracks, horizons=EVAL_HORIZONS) -> PredictionWindows:
    return prediction_windows(
        tracks, obs_len=OBS_LEN, pred_len=PRED_LEN, horizons=horizons, heading_lag=HEADING_LAG
    )


# ---------------------------------------------------------------------------------------------
# Fit
# ---------------------------------------------------------------------------------------------
def _timing_spreads(w: PredictionWindows) -> dict:
    """Robust spreads ``c`` [m/s] of the observed-speed timing and of the CV anchor (training
    windows of walking people).

    ``p_ln - v t`` (``v`` the observed speed along the observed heading) and the CV residual
    in the frame of the observed pose, each ``(1 - pi) N(0, (c t)^2) + pi N(0, kappa (c t)^2)``.
    """
    h = w.horizons
    out = {}
    c, pi, kappa = cal.calibrate_cv_scale(w.future_hf[..., 0] - w.speed[:, None] * h, h)
    out["timing_ln"] = {"c": c, "outlier_weight": pi, "outlier_ratio": kappa}
    cv = w.observed[:, -1, None, :] + w.last_velocity[:, None, :] * h[:, None]
    res = np.asarray(to_human_frame(w.future_at, w.pose[:, None, :])) - np.asarray(
        to_human_frame(cv, w.pose[:, None, :])
    )
    for axis, name in ((0, "cv_ln"), (1, "cv_lt")):
        c, pi, kappa = cal.calibrate_cv_scale(res[..., axis], h)
        out[name] = {"c": c, "outlier_weight": pi, "outlier_ratio": kappa}
    return out


def fit_split(
    scene: str,
    data_dir=None,
    *,
    k_range: Sequence[int] | None = None,
    quiet: bool = True,
    **em_overrides,
) -> tuple[dict, dict]:
    """The leave-one-out fit of one scene (module docstring).

    Returns:
      ``(parts, summary)`` as :func:`hrdanger.datasets.fit.fit_models`: ``parts`` holds the
      arguments of :func:`hrdanger.modelio.save_models` (``sm_paper``, ``sm_calibrated`` with
      its ``sigma_v``, ``class_gmms``, ``counts``) and ``calibration``.
    """
    if scene not in BENCHMARK_SCENES:
        raise ValueError(f"scene must be one of {', '.join(BENCHMARK_SCENES)}; got {scene!r}")
    settings = {**EM_SETTINGS, **em_overrides}
    em = {k: settings[k] for k in ("n_init", "seed", "max_iter", "tol", "reg_covar")}
    k_range = list(range(1, settings["k_max"] + 1)) if k_range is None else list(k_range)
    t_start = time.perf_counter()
    files = {s: load_benchmark(scene, s, data_dir) for s in ("train", "val")}
    tracks = {s: [tr for f in fs for tr in f.tracks.values()] for s, fs in files.items()}
    tp = training_paths(tracks["train"])
    tp_val = training_paths(tracks["val"])
    counts = tp.counts()
    _log(f"{scene}: {tp.n_candidates} training paths, classes {counts}", quiet)
    obs, obs_val = class_observations(tp), class_observations(tp_val)
    class_gmms, bic = {}, {}
    for c in CLASS_NAMES:
        fits, table = bic_sweep(obs[c], k_range, dt=tp.dt, quiet=quiet, label=f"{scene} {c}", **em)
        # held-out mean log-likelihood per point, for every K (model selection check)
        table["val_log_likelihood"] = [
            float(jnp.mean(fits[k].gmm.log_pdf(obs_val[c]))) for k in k_range
        ]
        table["n_val_points"] = int(obs_val[c].shape[0])
        bic[c] = table
        class_gmms[c] = fits[table["best_K"]].gmm
        _log(f"{scene} class {c}: K = {table['best_K']} by annotation-level BIC", quiet)

    sm_paper = StochasticModel()
    w_train = _windows(tracks["train"], horizons=CALIBRATION_HORIZONS)
    walking = w_train.select(w_train.speed >= WALKING_SPEED)
    calib = cal.calibrate_sm(walking.future_hf, walking.horizons, init=sm_paper)
    sm_cal = calib.model
    # on walking windows, as the SM: people standing still (exactly repeated positions in these
    # files) would collapse a spread fitted on all windows to zero
    spreads = _timing_spreads(walking)
    w_val = _windows(tracks["val"])
    w_val = w_val.select(w_val.speed >= WALKING_SPEED)
    cov_val, half_val = cal.band_coverage(sm_cal, w_val.future_hf)
    summary = {
        "data": {
            "benchmark": BENCHMARK,
            "test_scene": scene,
            "train_files": [f.name for f in files["train"]],
            "val_files": [f.name for f in files["val"]],
            "training_windows": tp.n_candidates,
            "backward_removed": tp.n_backward,
            "class_counts": counts,
            "val_paths": int(len(tp_val.paths)),
            "path_duration_s": 4.8,
            "dt_s": tp.dt,
            "calibration_windows": len(walking),
            "prediction_windows": len(w_train),
            "walking_speed_min": WALKING_SPEED,
            "heading_lag_annotations": HEADING_LAG,
        },
        "em": {**settings, "k_range": k_range},
        "bic": bic,
        "components": {c: int(class_gmms[c].n_components) for c in CLASS_NAMES},
        "calibration": {
            "paper": {f: float(getattr(sm_paper, f)) for f in ("v_ln", "sigma2_lt", "sigma2_v0")},
            "fitted": calib.as_dict(),
            "horizons_s": list(CALIBRATION_HORIZONS),
            "likelihood": "Gaussian core + outlier component (hrdanger.calibrate)",
        },
        "timing": spreads,
        "validation": {
            "horizons_s": list(EVAL_HORIZONS),
            "windows": len(w_val),
            "sm_band_coverage": [float(x) for x in cov_val],
            "sm_band_half_width": [float(x) for x in half_val],
        },
    }
    _log(f"{scene}: fit done in {time.perf_counter() - t_start:.0f} s", quiet)
    parts = {
        "sm_paper": sm_paper,
        "sm_calibrated": sm_cal,
        "class_gmms": class_gmms,
        "counts": counts,
        "calibration": calib,
    }
    return parts, summary


def fit_benchmark(
    data_dir=None,
    out: str | Path = modelio.BENCHMARK_MODELS_DIR,
    scenes: Sequence[str] = BENCHMARK_SCENES,
    *,
    quiet: bool = True,
    **em,
) -> list[Path]:
    """:func:`fit_split` for each scene, written to ``out/<scene>/``; returns the files."""
    benchmark_dir(data_dir, tuple(scenes))  # fail early, naming what is missing
    written = []
    for s in scenes:
        parts, summary = fit_split(s, data_dir, quiet=quiet, **em)
        written += modelio.save_models(
            Path(out) / s,
            sm_paper=parts["sm_paper"],
            sm_calibrated=parts["sm_calibrated"],
            class_gmms=parts["class_gmms"],
            counts=parts["counts"],
            summary=summary,
            sigma_v=parts["calibration"].s_ln,
        )
    return written


# ---------------------------------------------------------------------------------------------
# Evaluation
# ---------------------------------------------------------------------------------------------
def linear_fit_prediction(observed: np.ndarray, pred_len: int = PRED_LEN) -> np.ndarray:
    """The "linear" baseline: a least-squares line ``x(k) = a + b k`` through the observed
    positions ``(W, n, 2)`` at steps ``k = 0..n-1``, extrapolated to ``k = n .. n + pred_len - 1``.

    Returns ``(W, pred_len, 2)``.
    """
    n = observed.shape[1]
    k = np.arange(n, dtype=float)
    kc = k - k.mean()
    b = np.einsum("k,wkd->wd", kc, observed) / np.sum(kc**2)
    a = observed.mean(axis=1) - b * k.mean()
    kf = np.arange(n, n + pred_len, dtype=float)
    return a[:, None, :] + kf[None, :, None] * b[:, None, :]


def _steps() -> np.ndarray:
    return BENCHMARK_PERIOD * np.arange(1, PRED_LEN + 1)


@jax.jit
def _lateral_mode(model, p_ln):
    """Most likely lateral position of a mixture's conditional at ``p_ln (...)``: the best of a
    grid of 161 points over the component means +- 4 sd, refined by 30 Newton-free golden
    steps (a 1-D unimodal search in the winning grid cell)."""
    beta, mean, var = as_gmr(model).conditional(p_ln)
    sd = jnp.sqrt(var)
    lo = jnp.min(mean - 4 * sd, axis=-1)
    hi = jnp.max(mean + 4 * sd, axis=-1)
    g = jnp.linspace(0.0, 1.0, 161)
    x = lo[..., None] + (hi - lo)[..., None] * g

    def logf(y):
        comp = -0.5 * ((y[..., None] - mean[..., None, :]) ** 2 / var) - jnp.log(sd)
        return logsumexp(comp + jnp.log(jnp.maximum(beta[..., None, :], 1e-300)), axis=-1)

    i = jnp.argmax(logf(x), axis=-1)
    cell = (hi - lo) / 160.0
    a = jnp.take_along_axis(x, i[..., None], -1)[..., 0] - cell
    b = a + 2 * cell
    r = 0.6180339887498949

    def body(_, ab):
        a, b = ab
        c, d = b - r * (b - a), a + r * (b - a)
        left = logf(c[..., None])[..., 0] > logf(d[..., None])[..., 0]
        return jnp.where(left, a, c), jnp.where(left, d, b)

    a, b = jax.lax.fori_loop(0, 40, body, (a, b))
    return 0.5 * (a + b)


def _gauss_logpdf(x, var):
    return -0.5 * (x**2 / var + jnp.log(var) + LOG_2PI)


def kde_log_pdf(samples, x, floor: float = KDE_LOG_PDF_FLOOR):
    """Log density at ``x (..., 2)`` of the Gaussian KDE of ``samples (..., S, 2)``.

    The kernel covariance is the samples' unbiased covariance times Scott's factor squared,
    ``S^(-2 / (d + 4))`` with ``d = 2``, as ``scipy.stats.gaussian_kde``; the result is floored
    at ``floor`` (Trajectron++'s evaluation).
    """
    samples, x = jnp.asarray(samples), jnp.asarray(x)
    s = samples.shape[-2]
    mu = jnp.mean(samples, axis=-2, keepdims=True)
    d = samples - mu
    cov = jnp.einsum("...si,...sj->...ij", d, d) / (s - 1) * s ** (-2.0 / 6.0)
    a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]
    det = a * c - b * b
    r = x[..., None, :] - samples
    maha = (c[..., None] * r[..., 0] ** 2 - 2 * b[..., None] * r[..., 0] * r[..., 1]) + a[
        ..., None
    ] * r[..., 1] ** 2
    maha = maha / det[..., None]
    lp = logsumexp(-0.5 * maha, axis=-1) - jnp.log(s) - 0.5 * jnp.log(det) - LOG_2PI
    return jnp.maximum(lp, floor)


def _sample_hf(model, key, v, t, c_ln, n: int):
    """``(W, T, n, 2)`` human-frame samples of the position at times ``t (T,)`` for windows with
    observed speeds ``v (W,)``: ``p_ln ~ N(v t, (c_ln t)^2)``, ``p_lt`` from the model's lateral
    density (SM: ``N(0, sigma_p^2(t))``; mixtures: a component by ``beta(p_ln)``, then its
    Gaussian)."""
    k1, k2, k3 = jax.random.split(key, 3)
    shape = v.shape + t.shape + (n,)
    p_ln = (v[:, None] * t)[..., None] + (c_ln * t)[:, None] * jax.random.normal(k1, shape)
    z = jax.random.normal(k2, shape)
    if model_kind(model) == "sm":
        var = model.lateral_variance(model.v_ln * t)[:, None]
        return jnp.stack([p_ln, jnp.sqrt(var) * z], -1)
    beta, mean, var = as_gmr(model).conditional(p_ln)
    # the component by inverting the cumulative weights at one uniform per sample (a categorical
    # draw by Gumbel noise would cost K random numbers per sample)
    u = jax.random.uniform(k3, shape, dtype=beta.dtype)
    cdf = jnp.cumsum(beta, axis=-1)
    comp = jnp.minimum(jnp.sum(cdf < u[..., None] * cdf[..., -1:], axis=-1), beta.shape[-1] - 1)
    m = jnp.take_along_axis(mean, comp[..., None], -1)[..., 0]
    return jnp.stack([p_ln, m + jnp.sqrt(var[comp]) * z], -1)


_sample_hf_jit = jax.jit(_sample_hf, static_argnames="n")


@jax.jit
def _kde_nll_chunk(samples_hf, pose, truth):
    world = from_human_frame(samples_hf, pose[:, None, None, :])
    return -kde_log_pdf(world, truth)


def _model_nll(model, w: PredictionWindows, spreads: dict, calibration: dict | None):
    """``(W, 12)`` exact NLL per step of the SM / mixture models (module docstring)."""
    t = _steps()
    p = np.asarray(to_human_frame(w.future, w.pose[:, None, :]))
    c = spreads["timing_ln"]["c"]
    res_ln = p[..., 0] - w.speed[:, None] * t
    var_ln = (c * t) ** 2
    lon = _gauss_logpdf(res_ln, var_ln)
    if model_kind(model) == "sm":
        var_lt = np.asarray(model.lateral_variance(model.v_ln * t))
        lat = _gauss_logpdf(p[..., 1], var_lt)
        out = {"core": -(np.asarray(lon) + np.asarray(lat))}
        if calibration is not None:
            tl = spreads["timing_ln"]
            lon_r = cal.robust_log_pdf(res_ln, var_ln, tl["outlier_weight"], tl["outlier_ratio"])
            lat_r = cal.robust_log_pdf(
                p[..., 1], var_lt, calibration["outlier_weight"], calibration["outlier_ratio"]
            )
            out["robust"] = -(np.asarray(lon_r) + np.asarray(lat_r))
        return out
    lat = as_gmr(model).log_pdf(p[..., 1], p[..., 0])
    return {"core": -(np.asarray(lon) + np.asarray(lat))}


def _cv_nll(w: PredictionWindows, spreads: dict):
    t = _steps()
    cv = w.observed[:, -1, None, :] + w.last_velocity[:, None, :] * t[:, None]
    res = np.asarray(to_human_frame(w.future, w.pose[:, None, :])) - np.asarray(
        to_human_frame(cv, w.pose[:, None, :])
    )
    lp = _gauss_logpdf(res[..., 0], (spreads["cv_ln"]["c"] * t) ** 2) + _gauss_logpdf(
        res[..., 1], (spreads["cv_lt"]["c"] * t) ** 2
    )
    return -np.asarray(lp)


def _kde_nll(model, w: PredictionWindows, spreads: dict, key, n: int, chunk: int = 128):
    """``(W, 12)`` KDE NLL per step (Trajectron++'s), ``n`` samples per window and step."""
    t = jnp.asarray(_steps())
    out = []
    for i in range(0, len(w), chunk):
        sl = slice(i, i + chunk)
        pose = jnp.asarray(w.pose[sl])
        truth = jnp.asarray(w.future[sl])
        key, sub = jax.random.split(key)
        if model == "CV":
            k1, k2 = jax.random.split(sub)
            shape = (pose.shape[0], t.shape[0], n)
            v = jnp.asarray(w.last_velocity[sl])
            cv = jnp.asarray(w.observed[sl, -1])[:, None, :] + v[:, None, :] * t[:, None]
            cv_hf = to_human_frame(cv, pose[:, None, :])
            hf = jnp.stack(
                [
                    cv_hf[..., 0, None]
                    + spreads["cv_ln"]["c"] * t[:, None] * jax.random.normal(k1, shape),
                    cv_hf[..., 1, None]
                    + spreads["cv_lt"]["c"] * t[:, None] * jax.random.normal(k2, shape),
                ],
                -1,
            )
        else:
            hf = _sample_hf_jit(
                model, sub, jnp.asarray(w.speed[sl]), t, spreads["timing_ln"]["c"], n=n
            )
        out.append(np.asarray(_kde_nll_chunk(hf, pose, truth)))
    return np.concatenate(out)


def _most_likely_path(model, w: PredictionWindows, chunk: int = 256) -> np.ndarray:
    """World most likely path ``(W, 12, 2)``: ``p_ln = v t`` with the observed speed, ``p_lt``
    0 for the SM, the conditional mode for a mixture (``chunk`` windows at a time: the mode's
    grid holds ``161 K`` values per point)."""
    t = _steps()
    p_ln = w.speed[:, None] * t
    if model_kind(model) == "sm":
        p_lt = np.zeros_like(p_ln)
    else:
        p_lt = np.concatenate(
            [np.asarray(_lateral_mode(model, p_ln[i : i + chunk])) for i in range(0, len(w), chunk)]
        )
    q = np.stack([p_ln, p_lt], -1)
    return np.asarray(from_human_frame(q, w.pose[:, None, :]))


def _ade_fde(pred, truth) -> list[float]:
    err = np.linalg.norm(pred - truth, axis=-1)
    return [float(err.mean()), float(err[:, -1].mean())]


def published_anchors(data_dir=None) -> dict:
    """The published figures of the benchmark folder's ``SOURCE.md`` (its Markdown table):
    ``{row name: {scene or "avg": cell text}}``."""
    text = (benchmark_dir(data_dir, ()) / "SOURCE.md").read_text(encoding="utf-8")
    rows = [ln for ln in text.splitlines() if ln.startswith("|")]
    if len(rows) < 3:
        return {}
    head = [c.strip() for c in rows[0].strip("|").split("|")]
    out = {}
    for ln in rows[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if len(cells) == len(head):
            out[cells[0]] = dict(zip(head[1:], cells[1:]))
    return out


def _models_for(scene: str, models_root) -> tuple[dict, dict]:
    path = None if models_root is None else Path(models_root) / scene
    if path is None:
        return modelio.load_models(split=scene), modelio.load_summary(split=scene)
    return modelio.load_models(path), modelio.load_summary(path)


def evaluate_scene(
    scene: str, data_dir=None, models_root=None, *, n_samples: int = KDE_SAMPLES, seed: int = 0
) -> dict:
    """Every measure of the module docstring on one scene's test files (JSON-ready)."""
    models, summary = _models_for(scene, models_root)
    spreads = summary["timing"]
    calibration = summary["calibration"]["fitted"]
    tracks = split_tracks(scene, "test", data_dir)
    w = _windows(tracks)
    walking = w.speed >= WALKING_SPEED
    named = {"SM": models["sm_calibrated"], "GMR": models["gmr"], "GMM": models["gmm"]}
    res: dict = {"n_windows": len(w), "n_walking": int(walking.sum())}
    truth = w.future
    res["ade_fde"] = {name: _ade_fde(_most_likely_path(m, w), truth) for name, m in named.items()}
    t = _steps()
    cv = w.observed[:, -1, None, :] + w.last_velocity[:, None, :] * t[:, None]
    res["ade_fde"]["CV"] = _ade_fde(cv, truth)
    res["ade_fde"]["linear"] = _ade_fde(linear_fit_prediction(w.observed), truth)
    nll: dict = {}
    for name, m in named.items():
        out = _model_nll(m, w, spreads, calibration if name == "SM" else None)
        nll[name] = out["core"]
        if "robust" in out:
            nll["SM + outliers"] = out["robust"]
    nll["CV"] = _cv_nll(w, spreads)
    res["nll"] = {k: [float(x) for x in v.mean(axis=0)] for k, v in nll.items()}
    res["nll_median"] = {k: [float(x) for x in np.median(v, axis=0)] for k, v in nll.items()}
    key = jax.random.PRNGKey(seed)
    res["kde_nll"] = {}
    for name in ("SM", "GMR", "GMM", "CV"):
        key, sub = jax.random.split(key)
        m = "CV" if name == "CV" else named[name]
        res["kde_nll"][name] = float(_kde_nll(m, w, spreads, sub, n_samples).mean())
    ww = w.select(walking)
    res["coverage"], res["half_width"] = {}, {}
    for name, m in named.items():
        c, h = cal.band_coverage(m, ww.future_hf)
        res["coverage"][name], res["half_width"][name] = c.tolist(), h.tolist()
    # CV's lateral band, c_lt h around its prediction
    h = ww.horizons
    cv_at = ww.observed[:, -1, None, :] + ww.last_velocity[:, None, :] * h[:, None]
    cv_hf = np.asarray(to_human_frame(cv_at, ww.pose[:, None, :]))
    half = 3.0 * spreads["cv_lt"]["c"] * h
    res["coverage"]["CV"] = np.mean(
        np.abs(ww.future_hf[..., 1] - cv_hf[..., 1]) <= half, 0
    ).tolist()
    res["half_width"]["CV"] = half.tolist()
    timed = models["sm_timed"]
    if float(timed.sigma_v) > 0:
        p = ww.future_hf
        mean_ln, var_ln = (np.asarray(x) for x in timed.longitudinal_mean_var(h))
        var_lt = np.asarray(timed.lateral_variance_at(h))
        in_ln = np.abs(p[..., 0] - mean_ln) <= 3.0 * np.sqrt(var_ln)
        in_lt = np.abs(p[..., 1]) <= 3.0 * np.sqrt(var_lt)
        res["coverage"]["SM timed (2-D)"] = np.mean(in_ln & in_lt, 0).tolist()
    res["speed_median_walking"] = float(np.median(ww.speed))
    return res


def evaluate_benchmark(
    data_dir=None,
    models_root=None,
    scenes: Sequence[str] = BENCHMARK_SCENES,
    *,
    n_samples: int = KDE_SAMPLES,
    quiet: bool = True,
    previous: dict | None = None,
    on_scene=None,
) -> dict:
    """:func:`evaluate_scene` for each scene, their averages and the published anchors.

    ``previous``: an earlier result (its JSON); the scenes it holds under the same protocol are
    kept, not recomputed (a long run resumes). ``on_scene(res)`` is called after each scene with
    the result so far (to write it as it goes)."""
    t0 = time.perf_counter()
    benchmark_dir(data_dir, tuple(scenes))
    res: dict = {
        "benchmark": BENCHMARK,
        "protocol": {
            "obs_len": OBS_LEN,
            "pred_len": PRED_LEN,
            "step_s": BENCHMARK_PERIOD,
            "heading_lag_annotations": HEADING_LAG,
            "walking_speed_min": WALKING_SPEED,
            "kde_samples": n_samples,
            "kde_log_pdf_floor": KDE_LOG_PDF_FLOOR,
            "coverage_horizons_s": list(EVAL_HORIZONS),
        },
        "scenes": {},
    }
    kept = {}
    if previous is not None and previous.get("protocol") == res["protocol"]:
        kept = previous.get("scenes", {})
    res["anchors"] = published_anchors(data_dir)
    seconds = dict((previous or {}).get("seconds_per_scene", {})) if kept else {}
    # the kept scenes count as done from the start: every write holds every finished scene, so
    # a run stopped while it computes one loses that scene only
    done = {s: kept[s] for s in scenes if s in kept}

    def collect() -> None:  # the finished scenes, in the order asked, and their averages
        res["scenes"] = {k: done[k] for k in scenes if k in done}
        res["average"] = _average(res["scenes"])
        res["seconds_per_scene"] = {k: seconds[k] for k in res["scenes"] if k in seconds}

    for s in done:
        _log(f"{s}: kept from the earlier result", quiet)
    for s in [s for s in scenes if s not in done]:
        ts = time.perf_counter()
        done[s] = evaluate_scene(s, data_dir, models_root, n_samples=n_samples)
        seconds[s] = time.perf_counter() - ts
        _log(f"{s}: {done[s]['n_windows']} windows, {seconds[s]:.0f} s", quiet)
        collect()
        if on_scene is not None:
            on_scene(res)
    collect()
    res["seconds"] = time.perf_counter() - t0
    return res


def _average(scenes: dict) -> dict:
    """The mean over scenes of every number (the published tables' "avg")."""
    first = next(iter(scenes.values()))

    def mean(getter):
        return np.mean([getter(v) for v in scenes.values()], axis=0).tolist()

    out = {}
    for key in ("ade_fde", "nll", "kde_nll", "coverage", "half_width"):
        out[key] = {name: mean(lambda v, k=key, n=name: v[k][n]) for name in first[key]}
    return out


# ---------------------------------------------------------------------------------------------
# Markdown
# ---------------------------------------------------------------------------------------------
def to_markdown(res: dict) -> str:
    """``docs/results/eth-ucy.md`` from the JSON of :func:`evaluate_benchmark` (deterministic)."""
    scenes = list(res["scenes"])
    cols = scenes + ["avg"]
    get = {**res["scenes"], "avg": res["average"]}
    head = "| model | " + " | ".join(cols) + " |"
    sep = "|---" * (len(cols) + 1) + "|"
    anchors = res.get("anchors", {})
    out = [
        "# The motion models on the ETH/UCY benchmark (leave-one-out)",
        "",
        "Written by `hrnav evaluate --benchmark eth-ucy` from the numbers in",
        "[eth-ucy.json](eth-ucy.json); the protocol and every definition are in the docstring of",
        "`hrdanger/datasets/benchmark.py` and in [docs/models.md](../models.md). Models fitted",
        "on each scene's training files (the other four scenes) by `hrnav fit --benchmark eth-ucy`",
        "(`data/models/eth-ucy/`), tested on its test files: 8 observed and 12 predicted steps of",
        "0.4 s, every window of one person, pose and speed from the observed steps only.",
        "Windows per scene: "
        + ", ".join(f"{s} {res['scenes'][s]['n_windows']}" for s in scenes)
        + ".",
        "",
    ]
    missing = [s for s in BENCHMARK_SCENES if s not in scenes]
    if missing:
        out += [
            f"**Not evaluated yet: {', '.join(missing)}.** The column avg is the mean of the "
            f"{len(scenes)} scenes above, not comparable with the published five-scene averages; "
            "`hrnav evaluate --benchmark eth-ucy --resume` adds the missing scenes.",
            "",
        ]
    out += [
        "## ADE / FDE of the most likely path [m]",
        "",
        head,
        sep,
    ]
    for name in MODEL_ROWS:
        out.append(
            f"| {name} | "
            + " | ".join("{:.2f} / {:.2f}".format(*get[c]["ade_fde"][name]) for c in cols)
            + " |"
        )
    for name, row in sorted(anchors.items()):
        if any("/" in v for v in row.values()):  # an ADE / FDE row
            out.append(
                f"| *published: {name}* | " + " | ".join(row.get(c, "–") for c in cols) + " |"
            )
    out += [
        "",
        "## NLL of the true position, mean over the 12 steps [nats]",
        "",
        "Exact NLL under each model's density; KDE NLL from "
        f"{res['protocol']['kde_samples']:,} samples per step",
        "(Trajectron++'s estimator, floored at -20 per step).",
        "",
        head,
        sep,
    ]
    for name in DENSITY_ROWS:
        out.append(
            f"| {name} | " + " | ".join(f"{np.mean(get[c]['nll'][name]):.2f}" for c in cols) + " |"
        )
    for name in ("SM", "GMR", "GMM", "CV"):
        out.append(
            f"| {name}, KDE | " + " | ".join(f"{get[c]['kde_nll'][name]:.2f}" for c in cols) + " |"
        )
    for name, row in sorted(anchors.items()):
        if "NLL" in name:
            out.append(
                f"| *published: {name}* | " + " | ".join(row.get(c, "–") for c in cols) + " |"
            )
    hh = " | ".join(f"{h:g} s" for h in res["protocol"]["coverage_horizons_s"])
    out += [
        "",
        "## 3-sigma coverage of walking people [%] / median half-width [m]",
        "",
        "The lateral band at the true longitudinal position; for the timed SM the 2-D box of",
        "its speed spread and its lateral spread.",
        "",
        f"| scene | model | {hh} |",
        "|---" * (len(res["protocol"]["coverage_horizons_s"]) + 2) + "|",
    ]
    for c in cols:
        for name in get[c]["coverage"]:
            cells = []
            for i, cv in enumerate(get[c]["coverage"][name]):
                hw = get[c]["half_width"].get(name)
                cells.append(f"{100 * cv:.1f}" + ("" if hw is None else f" / {hw[i]:.2f}"))
            out.append(f"| {c} | {name} | " + " | ".join(cells) + " |")
    out += ["", "## NLL per step [nats]", "", "![NLL per step](../figures/eth-ucy-nll.png)", ""]
    return "\n".join(out)


def nll_figure(res: dict, path: str | Path) -> Path:
    """Per scene, each model's exact NLL at each of the 12 steps (0.4-4.8 s); written to
    ``path`` (PNG). Each scene has its own y axis: ETH's NLL (up to about 30 nats) would flatten
    the other scenes' differences of a nat or two. Needs matplotlib (``hrdanger[figures]``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = list(res["scenes"])
    t = BENCHMARK_PERIOD * np.arange(1, PRED_LEN + 1)
    fig, axes = plt.subplots(
        1, len(scenes), figsize=(max(3.2 * len(scenes), 5.0), 3.4), squeeze=False
    )
    axes = axes[0]
    for ax, s in zip(axes, scenes):
        for name in DENSITY_ROWS:
            ax.plot(t, res["scenes"][s]["nll"][name], marker=".", label=name)
        ax.set_title(f"{s} ({res['scenes'][s]['n_windows']} windows)")
        ax.set_xlabel("time ahead [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("NLL of the true position [nats]")  # every panel's scale is its own
    axes[-1].legend(fontsize=8)
    fig.suptitle("ETH/UCY leave-one-out: exact NLL per step (lower is better)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _check_benchmark(name: str, parser: argparse.ArgumentParser) -> None:
    if name != BENCHMARK:
        parser.error(f"--benchmark must be {BENCHMARK}; got {name!r}")


def _scenes(text: str, parser) -> tuple[str, ...]:
    scenes = tuple(s for s in text.split(",") if s)
    bad = [s for s in scenes if s not in BENCHMARK_SCENES]
    if bad or not scenes:
        parser.error(
            f"--scenes must be a comma list of {', '.join(BENCHMARK_SCENES)}; got {text!r}"
        )
    return scenes


def fit_main(argv: Sequence[str] | None = None) -> int:
    """``hrnav fit --benchmark eth-ucy``: the leave-one-out fits, written to ``--out``."""
    parser = argparse.ArgumentParser(
        prog="hrnav fit --benchmark eth-ucy",
        description="Fit the SM, class GMMs and GMR for each ETH/UCY scene on the other four "
        "scenes' training files (leave-one-out), writing data/models/eth-ucy/<scene>/.",
    )
    parser.add_argument("--benchmark", default=BENCHMARK, help=f"the benchmark ({BENCHMARK})")
    parser.add_argument(
        "--data-dir", default=None, help="data folder holding eth-ucy/ (default: $HRDANGER_DATA)"
    )
    parser.add_argument("--out", default=modelio.BENCHMARK_MODELS_DIR, help="output folder")
    parser.add_argument("--scenes", default=",".join(BENCHMARK_SCENES), help="scenes to fit")
    parser.add_argument("--k-max", type=int, default=EM_SETTINGS["k_max"], help="largest K tried")
    parser.add_argument("--n-init", type=int, default=EM_SETTINGS["n_init"], help="EM seeds per K")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    _check_benchmark(args.benchmark, parser)
    if args.k_max < 1 or args.n_init < 1:
        parser.error(f"--k-max and --n-init must be >= 1, got {args.k_max} and {args.n_init}")
    with jax.enable_x64(True):
        try:
            written = fit_benchmark(
                args.data_dir,
                args.out,
                _scenes(args.scenes, parser),
                quiet=args.quiet,
                k_max=args.k_max,
                n_init=args.n_init,
            )
        except (ValueError, FileNotFoundError) as e:
            print(f"hrnav fit: error: {e}", file=sys.stderr)
            return 2
    for p in written:
        print(p)
    return 0


def evaluate_main(argv: Sequence[str] | None = None) -> int:
    """``hrnav evaluate --benchmark eth-ucy``: JSON, Markdown and the NLL figure."""
    parser = argparse.ArgumentParser(
        prog="hrnav evaluate --benchmark eth-ucy",
        description="Evaluate the leave-one-out models on each ETH/UCY scene's test files "
        "(ADE/FDE, exact and KDE NLL, coverage) beside the published anchors.",
    )
    parser.add_argument("--benchmark", default=BENCHMARK, help=f"the benchmark ({BENCHMARK})")
    parser.add_argument(
        "--data-dir", default=None, help="data folder holding eth-ucy/ (default: $HRDANGER_DATA)"
    )
    parser.add_argument(
        "--models",
        default=None,
        help="folder with <scene>/models.npz (default: the package's data/models/eth-ucy)",
    )
    parser.add_argument("--scenes", default=",".join(BENCHMARK_SCENES), help="scenes to evaluate")
    parser.add_argument("--json", default="docs/results/eth-ucy.json", help="the numbers")
    parser.add_argument("--out", default="docs/results/eth-ucy.md", help="Markdown ('-': none)")
    parser.add_argument(
        "--figure", default="docs/figures/eth-ucy-nll.png", help="NLL figure ('-': none)"
    )
    parser.add_argument("--samples", type=int, default=KDE_SAMPLES, help="KDE samples per step")
    parser.add_argument(
        "--render",
        action="store_true",
        help="only write the Markdown (and figure) from an existing --json",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="keep the scenes an existing --json holds under the same protocol (the JSON is "
        "written after each scene)",
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    _check_benchmark(args.benchmark, parser)
    if args.samples < 10:
        parser.error(f"--samples must be >= 10, got {args.samples}")
    try:
        if args.render:
            res = json.loads(Path(args.json).read_text())
        else:
            previous = None
            if args.resume and args.json != "-" and Path(args.json).is_file():
                previous = json.loads(Path(args.json).read_text())

            def write(r):
                if args.json != "-":
                    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
                    Path(args.json).write_text(json.dumps(r, indent=1, sort_keys=True) + "\n")

            with jax.enable_x64(True):
                res = evaluate_benchmark(
                    args.data_dir,
                    args.models,
                    _scenes(args.scenes, parser),
                    n_samples=args.samples,
                    quiet=args.quiet,
                    previous=previous,
                    on_scene=write,
                )
            write(res)
    except (ValueError, FileNotFoundError) as e:
        print(f"hrnav evaluate: error: {e}", file=sys.stderr)
        return 2
    md = to_markdown(res)
    print(md)
    if args.out != "-":
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(md)
    if args.figure != "-":
        nll_figure(res, args.figure)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hrdanger.datasets.benchmark fit|evaluate ...``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("fit", "evaluate"):
        print(
            "usage: python -m hrdanger.datasets.benchmark fit|evaluate [options]", file=sys.stderr
        )
        return 2
    return (fit_main if argv[0] == "fit" else evaluate_main)(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
