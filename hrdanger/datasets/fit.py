"""Learn the human-motion models from BIWI ETH: ``hrnav fit --data-dir DIR``.

(``python -m hrdanger.datasets.fit``.)

Steps (method §3, §4, §6, §9):

1. Training paths from ETH (:func:`hrdanger.datasets.preprocess.training_paths`): 4.8 s
   windows in the human frame, backward paths removed, classes straight / rightward / leftward.
2. One GMM per class by the engine's EM (``hd.fit_gmm``) from k-means initialisations, for
   ``K = 1 .. k_max``; for each ``K`` the best of ``n_init`` seeds (``0 .. n_init-1``). ``K`` is
   chosen by BIC (**choice**: annotation-level BIC, below). The combined GMM and the GMRs of
   method §4 follow from the class GMMs and the class counts.
3. The SM calibrated on ETH prediction windows (:mod:`hrdanger.calibrate`), checked on Hotel.
4. ``models.npz`` and ``summary.json`` (:mod:`hrdanger.modelio`) written to ``--out`` only
   (default ``data/models`` under the working directory; never into the installed package).
   Run from the repository root, that is the committed copy, which the package ships through
   its ``hrdanger/data`` link (``data/README.md``).

The fit runs in float64 (``jax.enable_x64`` around it), as the committed models were made.

Annotation-level BIC. The paths are sampled every 0.1 s, but BIWI annotates a position every
0.4 s: three of every four points are spline interpolants and carry no information of their own.
The usual BIC, ``-2 n LL + p log n`` with ``n`` the number of points, counts each annotation four
times; on ETH it keeps falling up to ``K = 12`` for two classes. The BIC over the number of
annotated positions, ``n_eff = n dt / 0.4``, ``BIC_eff = -2 n_eff LL + p log n_eff`` (``LL`` the
mean log-likelihood per point, ``p = 6 K - 1``), has a minimum inside the range; both curves are
written to the summary.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import jax
import numpy as np

from hrdanger import calibrate as cal
from hrdanger import modelio
from hrdanger.datasets.biwi import ANNOTATION_PERIOD, data_dir, load_biwi
from hrdanger.datasets.preprocess import class_observations, prediction_windows, training_paths
from hrdanger.em import FitResult, fit_gmm
from hrdanger.modelio import CLASS_NAMES
from hrdanger.models import GMR, StochasticModel, combine_gmms, combine_gmrs

__all__ = [
    "CALIBRATION_HORIZONS",
    "EM_SETTINGS",
    "EVAL_HORIZONS",
    "WALKING_SPEED",
    "bic_sweep",
    "calibration_windows",
    "fit_class_gmm",
    "fit_models",
    "main",
]

#: EM settings of the committed fit.
EM_SETTINGS = {
    "k_max": 12,
    "n_init": 3,
    "seed": 0,
    "max_iter": 500,
    "tol": 1e-6,
    "reg_covar": 1e-6,
}
#: Horizons [s] of the calibration likelihood and of the reported coverage.
CALIBRATION_HORIZONS = tuple(0.5 * np.arange(1, 9))
EVAL_HORIZONS = (1.0, 2.0, 3.0, 4.0)
#: People slower than this at the last observation are standing, not walking: the SM (a walker
#: at constant speed) is not their model and their heading is noise. Choice; see docs/models.md.
WALKING_SPEED = 0.5
HEADING_LAG = 2


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def fit_class_gmm(
    xi: np.ndarray,
    n_components: int,
    *,
    n_init: int = EM_SETTINGS["n_init"],
    seed: int = EM_SETTINGS["seed"],
    max_iter: int = EM_SETTINGS["max_iter"],
    tol: float = EM_SETTINGS["tol"],
    reg_covar: float = EM_SETTINGS["reg_covar"],
) -> tuple[FitResult, int]:
    """Best (highest log-likelihood) of ``n_init`` EM runs from k-means seeds ``seed + i``.

    Returns:
      The best ``FitResult`` and its seed (``fit_class_gmm(xi, K, n_init=1, seed=that)``
      reproduces it).
    """
    best, best_seed = None, seed
    for i in range(n_init):
        r = fit_gmm(
            xi,
            n_components,
            key=jax.random.PRNGKey(seed + i),
            max_iter=max_iter,
            tol=tol,
            reg_covar=reg_covar,
        )
        if best is None or float(r.log_likelihood) > float(best.log_likelihood):
            best, best_seed = r, seed + i
    return best, best_seed


def bic_sweep(
    xi: np.ndarray,
    k_range: Sequence[int],
    *,
    dt: float = 0.1,
    quiet: bool = True,
    label: str = "",
    **em,
) -> tuple[dict[int, FitResult], dict]:
    """Fit every ``K`` of ``k_range`` and tabulate both BICs (module docstring).

    Returns:
      ``fits {K: FitResult}`` and a table ``{"K", "log_likelihood", "bic", "bic_eff", "n_iter",
      "converged", "seed", "n_points", "n_eff", "best_K"}`` (lists indexed like ``k_range``;
      ``seed`` is the winning k-means seed; ``best_K`` minimises ``bic_eff``).
    """
    n = xi.shape[0]
    n_eff = n * dt / ANNOTATION_PERIOD
    fits, rows = {}, []
    for k in k_range:
        t = time.perf_counter()
        r, best_seed = fit_class_gmm(xi, int(k), **em)
        fits[int(k)] = r
        ll = float(r.log_likelihood)
        p = 6 * int(k) - 1
        rows.append(
            (
                int(k),
                ll,
                -2.0 * n * ll + p * np.log(n),
                -2.0 * n_eff * ll + p * np.log(n_eff),
                int(r.n_iter),
                bool(r.converged),
                int(best_seed),
            )
        )
        _log(
            f"  {label} K={k:2d}  LL/point {ll:+.5f}  BIC_eff {rows[-1][3]:10.1f}  "
            f"iterations {int(r.n_iter)}{'' if r.converged else ' (max_iter)'}  "
            f"{time.perf_counter() - t:.1f} s",
            quiet,
        )
    cols = list(zip(*rows))
    table = {
        "K": list(cols[0]),
        "log_likelihood": list(cols[1]),
        "bic": list(cols[2]),
        "bic_eff": list(cols[3]),
        "n_iter": list(cols[4]),
        "converged": list(cols[5]),
        "seed": list(cols[6]),
        "n_points": int(n),
        "n_eff": float(n_eff),
    }
    table["best_K"] = int(table["K"][int(np.argmin(table["bic_eff"]))])
    table["best_K_pointwise_bic"] = int(table["K"][int(np.argmin(table["bic"]))])
    return fits, table


def calibration_windows(seq, horizons=CALIBRATION_HORIZONS):
    """Prediction windows of walking people (speed >= ``WALKING_SPEED``) for the SM."""
    w = prediction_windows(seq, horizons=horizons, heading_lag=HEADING_LAG)
    return w.select(w.speed >= WALKING_SPEED)


def fit_models(
    root: str | Path | None = None,
    *,
    k_range: Sequence[int] | None = None,
    quiet: bool = True,
    **em_overrides,
) -> tuple[dict, dict]:
    """Run the whole fit (module docstring).

    Args:
      root: BIWI folder (``None``: ``HRDANGER_DATA``).
      k_range: components to try for every class (default ``1 .. EM_SETTINGS["k_max"]``).
      quiet: no progress on stderr.
      em_overrides: replace entries of :data:`EM_SETTINGS` (``n_init``, ``seed``, ...).

    Returns:
      ``(parts, summary)``: ``parts`` has ``sm_paper``, ``sm_calibrated``, ``class_gmms``,
      ``counts`` (the arguments of :func:`hrdanger.modelio.save_models`), ``calibration`` and
      ``training``; ``summary`` is the JSON summary.
    """
    settings = {**EM_SETTINGS, **em_overrides}
    em = {k: settings[k] for k in ("n_init", "seed", "max_iter", "tol", "reg_covar")}
    k_range = list(range(1, settings["k_max"] + 1)) if k_range is None else list(k_range)
    root = data_dir(root)
    t_start = time.perf_counter()
    eth = load_biwi("eth", root)
    hotel = load_biwi("hotel", root)
    tp = training_paths(eth)
    counts = tp.counts()
    _log(
        f"ETH training paths: {tp.n_candidates} windows, {tp.n_backward} backward removed, "
        f"classes {counts}",
        quiet,
    )
    obs = class_observations(tp)
    class_gmms, bic = {}, {}
    for c in CLASS_NAMES:
        fits, table = bic_sweep(obs[c], k_range, dt=tp.dt, quiet=quiet, label=c, **em)
        bic[c] = table
        class_gmms[c] = fits[table["best_K"]].gmm
        _log(f"class {c}: K = {table['best_K']} by annotation-level BIC", quiet)

    sm_paper = StochasticModel()
    we = calibration_windows(eth)
    calib = cal.calibrate_sm(we.future_hf, we.horizons, init=sm_paper)
    sm_cal = calib.model
    _log(
        f"SM calibrated on {len(we)} ETH windows: v_ln {float(sm_cal.v_ln):.3f} m/s, "
        f"sigma2_lt {float(sm_cal.sigma2_lt):.3g}, sigma2_v0 {float(sm_cal.sigma2_v0):.4f}, "
        f"outliers {calib.outlier_weight:.3f}",
        quiet,
    )
    wh = calibration_windows(hotel, horizons=EVAL_HORIZONS)
    we_eval = calibration_windows(eth, horizons=EVAL_HORIZONS)
    coverage = {}
    for name, model in (("sm_paper", sm_paper), ("sm_calibrated", sm_cal)):
        coverage[name] = {}
        for seq_name, w in (("eth", we_eval), ("hotel", wh)):
            cov, half = cal.band_coverage(model, w.future_hf)
            coverage[name][seq_name] = {
                "coverage": [float(x) for x in cov],
                "median_half_width": [float(x) for x in half],
            }
    summary = {
        "data": {
            "train": "BIWI ETH (seq_eth)",
            "test": "BIWI Hotel (seq_hotel)",
            "training_windows": tp.n_candidates,
            "backward_removed": tp.n_backward,
            "class_counts": counts,
            "path_duration_s": 4.8,
            "dt_s": tp.dt,
            "calibration_windows_eth": len(we),
            "coverage_windows_hotel": len(wh),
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
        "coverage_3sigma": {"horizons_s": list(EVAL_HORIZONS), **coverage},
    }
    _log(f"fit done in {time.perf_counter() - t_start:.0f} s", quiet)
    parts = {
        "sm_paper": sm_paper,
        "sm_calibrated": sm_cal,
        "class_gmms": class_gmms,
        "counts": counts,
        "calibration": calib,
        "training": tp,
    }
    return parts, summary


def combined_models(parts: dict) -> tuple:
    """The combined GMM and class-weighted GMR of a fit's ``parts``."""
    gmms = [parts["class_gmms"][c] for c in CLASS_NAMES]
    counts = [parts["counts"][c] for c in CLASS_NAMES]
    return combine_gmms(gmms, counts), combine_gmrs([GMR(g) for g in gmms], counts)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: fit, write ``models.npz`` + ``summary.json``; 0 on success."""
    parser = argparse.ArgumentParser(
        prog="python -m hrdanger.datasets.fit",
        description="Fit the GMM/GMR models and calibrate the SM on BIWI ETH (method §3, §4, §6).",
    )
    parser.add_argument(
        "--data-dir",
        default=None,
        help="data folder holding biwi/ (or seq_eth/, seq_hotel/) (default: $HRDANGER_DATA)",
    )
    parser.add_argument(
        "--out",
        default="data/models",
        help="output folder, relative to the working directory (default data/models)",
    )
    parser.add_argument("--k-max", type=int, default=EM_SETTINGS["k_max"], help="largest K tried")
    parser.add_argument("--n-init", type=int, default=EM_SETTINGS["n_init"], help="EM seeds per K")
    parser.add_argument("--seed", type=int, default=EM_SETTINGS["seed"], help="first k-means seed")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    args = parser.parse_args(argv)
    if args.k_max < 1 or args.n_init < 1:
        parser.error(f"--k-max and --n-init must be >= 1, got {args.k_max} and {args.n_init}")
    with jax.enable_x64(True):
        try:
            parts, summary = fit_models(
                args.data_dir,
                quiet=args.quiet,
                k_max=args.k_max,
                n_init=args.n_init,
                seed=args.seed,
            )
        except (ValueError, FileNotFoundError) as e:
            print(f"hrdanger.datasets.fit: {e}", file=sys.stderr)
            return 2
        written = modelio.save_models(
            args.out,
            sm_paper=parts["sm_paper"],
            sm_calibrated=parts["sm_calibrated"],
            class_gmms=parts["class_gmms"],
            counts=parts["counts"],
            summary=summary,
            sigma_v=parts["calibration"].s_ln,
        )
    for p in written:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
