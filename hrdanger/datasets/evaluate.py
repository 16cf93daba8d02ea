"""Evaluate the human-motion models on held-out BIWI Hotel: ``hrnav evaluate``.

(``python -m hrdanger.datasets.evaluate``.) Trained on ETH (:mod:`hrdanger.datasets.fit`),
tested on Hotel, as the paper (method §6). Windows: the 20-annotation prediction windows of
:func:`hrdanger.datasets.preprocess.prediction_windows` (8 observed, 12 future at 0.4 s),
pose at the last observation with the causal 0.8 s heading.

Models:

- **CV**: constant velocity of the last observed period (0.4 s), the published anchor. For its
  density, a Gaussian lateral error ``N(lt_CV(h), (c h)^2)`` around its prediction, ``c``
  fitted on ETH with the same robust likelihood as the SM (core of a Gaussian-with-outlier fit).
- **SM paper**, **SM calibrated** (``hd.load_models()``): ``N(0, sigma_p^2(p_ln))``.
- **GMR**: the class-weighted mixture of the class GMRs (method §4, the planner's GMR model).
- **GMM**: the combined bivariate GMM (method §3); its lateral density is its exact conditional
  ``f_GMM(p_lt | p_ln)`` (the GMR of the combined GMM).

Metrics, at horizons ``h`` = 1, 2, 3, 4 s, on the windows of people walking (speed >= 0.5 m/s
at the last observation; standing people have no heading and no SM):

- **NLL**: conditional lateral negative log-likelihood ``-log f(p_lt | p_ln)`` of the true
  position, every model's lateral density evaluated at the person's true longitudinal position
  (**choice**: one definition for all models; it is the quantity the interval danger indices
  DI_SM and DI_GMR integrate; the SM and GMR have no time-indexed longitudinal density, and the
  GMM's longitudinal marginal spans the whole path, not the position at time ``h``). Mean and
  median over windows, in nats.
- **Band coverage / width**: fraction of true positions within 3 standard deviations of the
  lateral mean at the true ``p_ln`` (GMR and GMM: law-of-total-variance variance, so labelled),
  and the band's median half-width.
- The NLL table also has the calibrated SM's full robust density (core + outlier component of
  :mod:`hrdanger.calibrate`), and the region table the GMR/GMM regions with the total variance.
- **Region coverage**: fraction of true positions inside ``hd.future_region(model, pose,
  horizon=4.0)`` (the region that gates the planner's danger; GMR/GMM regions at the engine's
  1.2 m/s, once with the paper's Calinon variance and once with the law of total variance, the
  engine's default; every row names its variance), and the region's area.
- **ADE/FDE** of the mean path over 4.8 s (12 steps of 0.4 s) on all windows, as published
  tables do: the SM's path is ``(v_ln t, 0)``; the time-free GMR and GMM follow their lateral mean
  ``m(p_ln)`` timed with the calibrated SM speed. A second column pair times every model with
  the person's observed speed instead (0.8 s velocity), which isolates the lateral model.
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

from hrdanger import calibrate as cal
from hrdanger.datasets.biwi import ANNOTATION_PERIOD, data_dir, load_biwi
from hrdanger.datasets.fit import (
    CALIBRATION_HORIZONS,
    EVAL_HORIZONS,
    HEADING_LAG,
    WALKING_SPEED,
)
from hrdanger.datasets.preprocess import PredictionWindows, prediction_windows
from hrdanger.frames import from_human_frame, to_human_frame
from hrdanger.modelio import load_models, load_summary
from hrdanger.models import as_gmr, model_kind
from hrdanger.models import lateral_mean_var as model_mean_var
from hrdanger.numerics import LOG_2PI
from hrdanger.regions import future_region

__all__ = [
    "MODEL_NAMES",
    "VARIANCES",
    "evaluate",
    "lateral_log_pdf",
    "lateral_mean_var",
    "main",
    "points_in_convex_polygon",
    "polygon_area",
    "to_json",
    "to_markdown",
]

MODEL_NAMES = ("CV", "SM paper", "SM calibrated", "GMR", "GMM")
REGION_HORIZON = 4.0
#: The GMR summary variances (method §4), as the tables name them.
VARIANCES = {"calinon": "Calinon variance", "total": "total variance"}
#: The variance of the band table's GMR/GMM rows (its docstring's choice).
BAND_VARIANCE = "total"


def labelled(name: str, variance: str | None) -> str:
    """A table row's model name with the GMR variance it uses, e.g. ``GMR (total variance)``;
    a name that already ends in a parenthesis takes the variance inside it:
    ``GMR (class-weighted, total variance)``."""
    if variance is None:
        return name
    if name.endswith(")"):
        return f"{name[:-1]}, {VARIANCES[variance]})"
    return f"{name} ({VARIANCES[variance]})"


@jax.jit
def lateral_log_pdf(model, p_lt, p_ln):
    """``log f(p_lt | p_ln)`` of an SM, GMR, MixtureGMR or GMM (its exact conditional).

    Computed in the log domain (a pdf far in the tails underflows to 0, its NLL to inf).
    """
    if model_kind(model) == "sm":
        return model.log_pdf(p_lt, p_ln)
    return as_gmr(model).log_pdf(p_lt, p_ln)


#: :func:`hrdanger.models.lateral_mean_var` compiled once per model (``variance`` static).
lateral_mean_var = jax.jit(model_mean_var, static_argnames="variance")


def points_in_convex_polygon(points, poly) -> np.ndarray:
    """Whether ``points (..., P, 2)`` lie in convex CCW polygons ``poly (..., M, 2)``.

    Repeated vertices (the padding of ``hd.future_region``) are ignored; the boundary counts as
    inside.
    """
    points, poly = np.asarray(points, float), np.asarray(poly, float)
    edge = np.roll(poly, -1, axis=-2) - poly  # (..., M, 2)
    rel = points[..., :, None, :] - poly[..., None, :, :]  # (..., P, M, 2)
    cross = edge[..., None, :, 0] * rel[..., 1] - edge[..., None, :, 1] * rel[..., 0]
    degenerate = np.hypot(edge[..., 0], edge[..., 1]) < 1e-12
    scale = np.hypot(edge[..., 0], edge[..., 1])[..., None, :]
    return np.all((cross >= -1e-12 * scale) | degenerate[..., None, :], axis=-1)


def polygon_area(poly) -> np.ndarray:
    """Shoelace area of polygons ``(..., M, 2)`` (repeated vertices add nothing)."""
    x, y = np.asarray(poly)[..., 0], np.asarray(poly)[..., 1]
    return 0.5 * np.abs(np.sum(x * np.roll(y, -1, -1) - np.roll(x, -1, -1) * y, axis=-1))


# Compiled once per model: op-by-op evaluation compiles every primitive for every shape.
_region = jax.jit(future_region, static_argnames=("horizon", "variance"))


def _cv_world(w: PredictionWindows, times) -> np.ndarray:
    """Constant-velocity predictions ``(W, T, 2)`` from the last observed period."""
    return w.observed[:, -1, None, :] + w.last_velocity[:, None, :] * np.asarray(times)[:, None]


def _mean_path(model, w: PredictionWindows, speed, times) -> np.ndarray:
    """World mean path ``(W, T, 2)``: ``p_ln = speed t``, ``p_lt = m(p_ln)``."""
    p_ln = np.asarray(speed)[:, None] * np.asarray(times)[None, :]
    mean, _ = lateral_mean_var(model, p_ln)
    q = np.stack([p_ln, np.asarray(mean)], axis=-1)
    return np.asarray(from_human_frame(q, w.pose[:, None, :]))


def _ade_fde(pred, truth) -> tuple[float, float]:
    err = np.linalg.norm(pred - truth, axis=-1)
    return float(err.mean()), float(err[:, -1].mean())


def evaluate(
    root=None, models: dict | None = None, calibration: dict | None = None, quiet: bool = True
) -> dict:
    """All metrics of the module docstring; returns a JSON-ready dict.

    Args:
      root: BIWI folder (``None``: ``HRDANGER_DATA``).
      models: ``hd.load_models()``-style dict (default: the package's models).
      calibration: the fit summary's ``calibration.fitted`` entry; with it, the NLL table also
        has the calibrated SM's full robust density (core + outlier component).
    """
    t_start = time.perf_counter()
    root = data_dir(root)
    if models is None:
        models = load_models()
        calibration = (
            load_summary()["calibration"]["fitted"] if calibration is None else calibration
        )
    eth, hotel = load_biwi("eth", root), load_biwi("hotel", root)

    # CV anchor's lateral spread, fitted on ETH walking windows like the SM.
    we = prediction_windows(eth, horizons=CALIBRATION_HORIZONS, heading_lag=HEADING_LAG)
    we = we.select(we.speed >= WALKING_SPEED)
    cv_lt = np.asarray(to_human_frame(_cv_world(we, we.horizons), we.pose[:, None, :]))[..., 1]
    c_cv, pi_cv, kappa_cv = cal.calibrate_cv_scale(we.future_hf[..., 1] - cv_lt, we.horizons)

    all_w = prediction_windows(hotel, horizons=EVAL_HORIZONS, heading_lag=HEADING_LAG)
    walking = all_w.speed >= WALKING_SPEED
    w = all_w.select(walking)
    h = w.horizons
    p = w.future_hf
    cv_hf = np.asarray(to_human_frame(_cv_world(w, h), w.pose[:, None, :]))

    named = {
        "SM paper": models["sm_paper"],
        "SM calibrated": models["sm_calibrated"],
        "GMR": models["gmr"],
        "GMM": models["gmm"],
    }
    res: dict = {
        "horizons_s": [float(x) for x in h],
        "n_windows_all": len(all_w),
        "n_windows_walking": len(w),
        "n_behind": [int(x) for x in np.sum(p[..., 0] <= 0, axis=0)],
        "cv_lateral_scale": {"c": c_cv, "outlier_weight": pi_cv, "outlier_ratio": kappa_cv},
        "nll_mean": {},
        "nll_median": {},
        "band_coverage": {},
        "band_half_width": {},
        "band_variance": {},
        "region_coverage": {},
        "region_area": {},
    }
    # CV density: lateral N(lt_CV(h), (c h)^2).
    var_cv = (c_cv * h) ** 2
    nll_cv = 0.5 * ((p[..., 1] - cv_hf[..., 1]) ** 2 / var_cv + np.log(var_cv) + LOG_2PI)
    res["nll_mean"]["CV"] = nll_cv.mean(0).tolist()
    res["nll_median"]["CV"] = np.median(nll_cv, 0).tolist()
    half_cv = 3.0 * c_cv * h
    res["band_coverage"]["CV"] = np.mean(np.abs(p[..., 1] - cv_hf[..., 1]) <= half_cv, 0).tolist()
    res["band_half_width"]["CV"] = half_cv.tolist()
    for name, model in named.items():
        nll = -np.asarray(lateral_log_pdf(model, p[..., 1], p[..., 0]))
        res["nll_mean"][name] = nll.mean(0).tolist()
        res["nll_median"][name] = np.median(nll, 0).tolist()
        variance = None if model_kind(model) == "sm" else BAND_VARIANCE
        cov, half = cal.band_coverage(model, p, variance=variance or BAND_VARIANCE)
        res["band_coverage"][name] = cov.tolist()
        res["band_half_width"][name] = half.tolist()
        res["band_variance"][name] = variance
        # every region row names its variance: the default changed once, and an unlabelled
        # row would silently follow it
        variants = [(name, {})]
        if model_kind(model) != "sm":
            variants = [(labelled(name, v), {"variance": v}) for v in VARIANCES]
        for label, kw in variants:
            poly = np.asarray(_region(model, jnp.asarray(w.pose), REGION_HORIZON, **kw))
            inside = points_in_convex_polygon(w.future_at, poly)
            res["region_coverage"][label] = inside.mean(0).tolist()
            res["region_area"][label] = float(np.median(polygon_area(poly)))
    if calibration is not None:
        # The calibrated SM's full robust density, core Gaussian + outlier component.
        var = np.asarray(models["sm_calibrated"].lateral_variance(p[..., 0]))
        lp = cal.robust_log_pdf(
            p[..., 1], var, calibration["outlier_weight"], calibration["outlier_ratio"]
        )
        nll = -np.asarray(lp)
        res["nll_mean"]["SM calibrated + outliers"] = nll.mean(0).tolist()
        res["nll_median"]["SM calibrated + outliers"] = np.median(nll, 0).tolist()

    # Mean-path ADE/FDE over 12 annotated steps, on all windows and on walking ones.
    times = ANNOTATION_PERIOD * np.arange(1, all_w.future.shape[1] + 1)
    v_cal = float(models["sm_calibrated"].v_ln)
    res["ade_fde"] = {}
    for subset, ww in (("all", all_w), ("walking", w)):
        rows = {"CV": {"model_speed": _ade_fde(_cv_world(ww, times), ww.future)}}
        for name, model in named.items():
            speed = float(model.v_ln) if model_kind(model) == "sm" else v_cal
            rows[name] = {
                "model_speed": _ade_fde(
                    _mean_path(model, ww, np.full(len(ww), speed), times), ww.future
                ),
                "observed_speed": _ade_fde(_mean_path(model, ww, ww.speed, times), ww.future),
            }
        res["ade_fde"][subset] = rows

    # Sensitivity of the calibrated SM's band coverage to the windowing.
    sens = {}
    for label, lag, only_walking in (
        ("walking, heading over 0.8 s (main)", HEADING_LAG, True),
        ("walking, heading over 0.4 s", 1, True),
        ("all windows, standing people included", HEADING_LAG, False),
    ):
        ww = prediction_windows(hotel, horizons=EVAL_HORIZONS, heading_lag=lag)
        if only_walking:
            ww = ww.select(ww.speed >= WALKING_SPEED)
        sens[label] = {
            name: cal.band_coverage(models[key], ww.future_hf)[0].tolist()
            for name, key in (("SM paper", "sm_paper"), ("SM calibrated", "sm_calibrated"))
        }
        sens[label]["n_windows"] = len(ww)
    res["coverage_sensitivity"] = sens
    res["seconds"] = time.perf_counter() - t_start
    if not quiet:
        print(f"evaluated {len(w)} walking / {len(all_w)} Hotel windows", file=sys.stderr)
    return res


def _fmt_row(name, values, fmt):
    return f"| {name} | " + " | ".join(fmt.format(v) for v in values) + " |"


def _summary(res: dict) -> list[str]:
    """A paragraph of the key numbers (for the README)."""
    pct = lambda xs: "/".join(f"{100 * x:.0f}" for x in xs)  # noqa: E731
    cal, paper = res["band_coverage"]["SM calibrated"], res["band_coverage"]["SM paper"]
    half = res["band_half_width"]["SM calibrated"]
    cv = res["ade_fde"]["all"]["CV"]["model_speed"]
    obs = res["ade_fde"]["all"]["SM calibrated"]["observed_speed"]
    reg = res["region_coverage"]
    return [
        "Trained on BIWI ETH and tested on Hotel, the calibrated linear stochastic model's",
        f"3-sigma band holds {pct(cal)}% of the true positions of walking people at 1/2/3/4 s",
        f"(the paper's parameters: {pct(paper)}%) with a median half-width of {half[0]:.2f} m at",
        f"1 s and {half[-1]:.2f} m at 4 s. The constant-velocity anchor reaches ADE/FDE",
        f"{cv[0]:.2f}/{cv[1]:.2f} m over 4.8 s (published: 0.32/0.61 m); the mean paths of",
        f"all models, timed with the observed speed, give {obs[0]:.2f}/{obs[1]:.2f} m (their",
        "lateral means add nothing to a straight line). The GMR and GMM future regions with the",
        f"paper's Calinon variance hold only {pct(reg[labelled('GMR', 'calinon')])}% of the true",
        f"positions; with the total variance {pct(reg[labelled('GMR', 'total')])}%.",
    ]


def to_markdown(res: dict) -> str:
    """The evaluation tables as Markdown (docs/results/evaluation.md)."""
    h = res["horizons_s"]
    hh = " | ".join(f"{x:g} s" for x in h)
    sep = "|---" * (len(h) + 1) + "|"
    out = [
        "# Model evaluation on BIWI Hotel (trained on ETH)",
        "",
        "Written by `hrnav evaluate --data-dir DIR --out docs/results/evaluation.md`",
        "(`python -m hrdanger.datasets.evaluate`) from the numbers it writes beside it,",
        "`evaluation.json`; definitions in the docstring of `hrdanger/datasets/evaluate.py` and",
        "in [docs/models.md](../models.md). Rows that use a GMR summary variance name it.",
        f"Hotel prediction windows: {res['n_windows_all']} (8 observed + 12 future annotations,",
        f"stride 0.4 s); {res['n_windows_walking']} of people walking (>= 0.5 m/s) at the last",
        "observation. Probabilistic metrics use the walking windows; ADE/FDE all windows.",
        "",
        "## Summary",
        "",
        *_summary(res),
        "",
        "## Conditional lateral NLL, -log f(p_lt | true p_ln) [nats], mean (median)",
        "",
        f"| model | {hh} |",
        sep,
    ]
    for name in res["nll_mean"]:
        vals = [
            f"{m:.2f} ({md:.2f})" for m, md in zip(res["nll_mean"][name], res["nll_median"][name])
        ]
        out.append(_fmt_row(name, vals, "{}"))
    out += [
        "",
        "Points behind the person (p_ln <= 0) per horizon: "
        + ", ".join(str(n) for n in res["n_behind"])
        + " (their SM density is the var_min floor).",
        "",
        "## 3-sigma band at the true p_ln: coverage [%] / median half-width [m]",
        "",
        f"| model | {hh} |",
        sep,
    ]
    for name in MODEL_NAMES:
        vals = [
            f"{100 * c:.1f} / {w:.2f}"
            for c, w in zip(res["band_coverage"][name], res["band_half_width"][name])
        ]
        out.append(_fmt_row(labelled(name, res["band_variance"].get(name)), vals, "{}"))
    out += [
        "",
        "## Future position region (`hd.future_region`, T_R = 4 s): coverage [%], median area",
        "",
        f"| model | {hh} | area [m^2] |",
        "|---" * (len(h) + 2) + "|",
    ]
    for name in res["region_coverage"]:
        vals = [f"{100 * c:.1f}" for c in res["region_coverage"][name]]
        vals.append(f"{res['region_area'][name]:.1f}")
        out.append(_fmt_row(name, vals, "{}"))
    for subset in ("all", "walking"):
        rows = res["ade_fde"][subset]
        n = res["n_windows_all"] if subset == "all" else res["n_windows_walking"]
        out += [
            "",
            f"## Mean-path ADE / FDE over 4.8 s [m], {subset} windows ({n})",
            "",
            "| model | model's speed | observed speed |",
            "|---|---|---|",
        ]
        for name in MODEL_NAMES:
            ms = rows[name]["model_speed"]
            obs = rows[name].get("observed_speed")
            obs_s = "—" if obs is None else f"{obs[0]:.3f} / {obs[1]:.3f}"
            out.append(f"| {name} | {ms[0]:.3f} / {ms[1]:.3f} | {obs_s} |")
    out += [
        "",
        "Published constant-velocity anchor on Hotel: 0.32 / 0.61 m (method §6).",
        "",
        "## Coverage of the 3-sigma band under other windowings [%]",
        "",
        f"| windows | model | {hh} |",
        "|---" * (len(h) + 2) + "|",
    ]
    for label, row in res["coverage_sensitivity"].items():
        for name in ("SM paper", "SM calibrated"):
            vals = [f"{100 * c:.1f}" for c in row[name]]
            out.append(f"| {label} ({row['n_windows']}) | {name} | " + " | ".join(vals) + " |")
    c = res["cv_lateral_scale"]
    out += [
        "",
        f"CV anchor's lateral spread fitted on ETH: sigma(h) = {c['c']:.3f} h m "
        f"(outlier share {c['outlier_weight']:.3f}).",
        "",
    ]
    return "\n".join(out)


def to_json(res: dict) -> str:
    """The numbers as the JSON that :func:`to_markdown` renders the same text from (floats
    written exactly, so a re-render from the file is identical)."""
    return json.dumps(res, indent=1) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: evaluate, print the tables, write Markdown (and JSON); 0 on success."""
    parser = argparse.ArgumentParser(
        prog="python -m hrdanger.datasets.evaluate",
        description="Evaluate SM, GMR, GMM and constant velocity on BIWI Hotel (method §6).",
    )
    parser.add_argument("--data-dir", default=None, help="BIWI folder (default: $HRDANGER_DATA)")
    parser.add_argument(
        "--models", default=None, help="folder with models.npz (default: the package's models)"
    )
    parser.add_argument(
        "--out", default="docs/results/evaluation.md", help="Markdown output ('-' for none)"
    )
    parser.add_argument(
        "--json",
        default=None,
        help="write the numbers the Markdown is rendered from here (default: beside --out, "
        "with the suffix .json; none with --out -)",
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    with jax.enable_x64(True):  # the models as fitted, in float64
        try:
            models = load_models(args.models)
            fitted = load_summary(args.models)["calibration"]["fitted"]
            res = evaluate(args.data_dir, models, fitted, quiet=args.quiet)
        except (ValueError, FileNotFoundError) as e:
            print(f"hrdanger.datasets.evaluate: {e}", file=sys.stderr)
            return 2
    md = to_markdown(res)
    print(md)
    json_path = args.json
    if json_path is None and args.out != "-":
        json_path = str(Path(args.out).with_suffix(".json"))
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(to_json(res))
    if args.out != "-":
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
