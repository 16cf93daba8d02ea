"""The paper's model figures from the real data (``python -m hrdanger.datasets.figures``).

- ``fig1_rollouts.png`` (paper Fig. 1): 80 paths of the linear stochastic model over 13 s beside
  the real ETH paths of people leaving the building (tracks that start at the door in the east
  wall of ``map.xml``), all in the human frame of their first pose. Left the paper's SM, right the
  calibrated one.
- ``fig4_gmm_gmr.png`` (paper Fig. 4): per class, top the GMM components at 3 standard deviations
  over the training paths; bottom the GMR mean path with its 3-sigma band (the paper's Calinon
  variance, solid; the law-of-total-variance band, dashed).
- ``calibration.png``: predicted versus observed lateral spread on Hotel by horizon (coverage of
  the 3-sigma band, its median half-width beside the observed quantiles of ``|p_lt|``, and the
  lateral offsets themselves with the bands).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import jax
import numpy as np

from hrdanger import calibrate as cal
from hrdanger.datasets.biwi import data_dir, load_biwi, resample_track
from hrdanger.datasets.fit import EVAL_HORIZONS, calibration_windows
from hrdanger.datasets.preprocess import CLASS_LONG_NAMES, training_paths
from hrdanger.frames import to_human_frame
from hrdanger.modelio import CLASS_NAMES, load_models
from hrdanger.models import StochasticModel

__all__ = ["building_exit_paths", "fig1", "fig4", "calibration_figure", "main", "sm_rollouts"]

#: The ETH building door: the gap in the east wall of map.xml, between y = 4.89 and 6.36 at
#: x = 14.2. People "leaving the building" start within this box.
ETH_DOOR = {"x_min": 11.0, "y_min": 3.1, "y_max": 8.1}


def sm_rollouts(model: StochasticModel, n_paths: int, duration: float, seed: int = 0):
    """Sample paths of the SM (method §2): ``(n_paths, n_steps + 1, 2)`` in the human frame.

    ``p_ln = v_ln k dt``; ``[p_lt, v_lt](k+1) = A [p_lt, v_lt](k) + G w``, ``w ~ N(0,
    sigma2_lt)``, starting at ``p_lt = 0`` and ``v_lt ~ N(0, sigma2_v0)``.
    """
    dt = float(model.dt)
    n = int(round(duration / dt))
    rng = np.random.default_rng(seed)
    w = rng.normal(0.0, np.sqrt(float(model.sigma2_lt)), size=(n_paths, n))
    v = rng.normal(0.0, np.sqrt(float(model.sigma2_v0)), size=n_paths)
    p = np.zeros((n_paths, n + 1))
    for k in range(n):
        p[:, k + 1] = p[:, k] + dt * v
        v = v + dt * w[:, k]
    ln = float(model.v_ln) * dt * np.arange(n + 1)
    return np.stack([np.broadcast_to(ln, p.shape), p], axis=-1)


def building_exit_paths(eth, duration: float = 13.0) -> list[np.ndarray]:
    """Real ETH paths leaving the building, each ``(m, 2)`` in its first pose's human frame."""
    out = []
    for tr in eth.tracks.values():
        x0, y0 = tr.xy[0]
        if not (x0 > ETH_DOOR["x_min"] and ETH_DOOR["y_min"] < y0 < ETH_DOOR["y_max"]):
            continue
        if len(tr) < 4:
            continue
        r = resample_track(tr)
        keep = r.t - r.t[0] <= duration + 1e-9
        pose = np.array([r.xy[0, 0], r.xy[0, 1], r.heading[0]])
        out.append(np.asarray(to_human_frame(r.xy[keep], pose)))
    return out


def _ellipse(ax, mean, cov, n_sigma=3.0, **kw):
    vals, vecs = np.linalg.eigh(np.asarray(cov))
    t = np.linspace(0, 2 * np.pi, 100)
    pts = (vecs @ (n_sigma * np.sqrt(vals)[:, None] * np.stack([np.cos(t), np.sin(t)]))).T
    ax.plot(mean[0] + pts[:, 0], mean[1] + pts[:, 1], **kw)


def _save(fig, title: str, out: Path) -> Path:
    """Title, lay out, write ``out`` (130 dpi) and close ``fig``; returns ``out``."""
    import matplotlib.pyplot as plt

    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def fig1(eth, models, out: Path, n_paths: int = 80, duration: float = 13.0, seed: int = 0):
    import matplotlib.pyplot as plt

    real = building_exit_paths(eth, duration)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    for ax, key, title in (
        (axes[0], "sm_paper", "paper SM"),
        (axes[1], "sm_calibrated", "calibrated SM"),
    ):
        sm = models[key]
        roll = sm_rollouts(sm, n_paths, duration, seed)
        for p in roll:
            ax.plot(p[:, 0], p[:, 1], color="tab:orange", lw=0.7, alpha=0.7)
        for p in real:
            ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=0.8, alpha=0.8)
        ax.plot([], [], color="tab:orange", label=f"{n_paths} SM rollouts, {duration:g} s")
        ax.plot([], [], color="tab:blue", label=f"{len(real)} ETH paths leaving the building")
        ax.set_title(
            f"{title}: v_ln = {float(sm.v_ln):.2f} m/s, sigma2_lt = {float(sm.sigma2_lt):.2g}, "
            f"sigma2_v0 = {float(sm.sigma2_v0):.3g}",
            fontsize=9,
        )
        ax.set_xlabel("p_ln [m]")
        ax.set_xlim(
            -0.5, 1.05 * max(float(np.max(roll[..., 0])), max(float(np.max(p[:, 0])) for p in real))
        )
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    axes[0].set_ylabel("p_lt [m]")
    return _save(
        fig, "Fig. 1: linear stochastic model against real paths (human frame of the start)", out
    )


def fig4(eth, models, out: Path):
    import matplotlib.pyplot as plt

    tp = training_paths(eth)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), sharex=True, sharey=True)
    p_ln = np.linspace(0.0, float(np.max(tp.paths[..., 0])), 200)
    for j, c in enumerate(CLASS_NAMES):
        paths = tp.paths[tp.labels == j]
        gmm = models[f"gmm_{c}"]
        gmr = models[f"gmr_{c}"]
        for ax in axes[:, j]:
            for p in paths:
                ax.plot(p[:, 0], p[:, 1], color="0.6", lw=0.4, alpha=0.6)
            ax.grid(alpha=0.3)
        for k in range(gmm.n_components):
            _ellipse(axes[0, j], np.asarray(gmm.means[k]), np.asarray(gmm.covs[k]), color="C3")
            axes[0, j].plot(*np.asarray(gmm.means[k]), "o", color="C3", ms=3)
        axes[0, j].set_title(
            f"({'abc'[j]}) {CLASS_LONG_NAMES[c]}: {len(paths)} paths, "
            f"K = {gmm.n_components} components (3 sigma)",
            fontsize=10,
        )
        mean, var_c = (np.asarray(a) for a in gmr.mean_var(p_ln, kind="calinon"))
        _, var_t = (np.asarray(a) for a in gmr.mean_var(p_ln, kind="total"))
        ax = axes[1, j]
        ax.fill_between(
            p_ln, mean - 3 * np.sqrt(var_c), mean + 3 * np.sqrt(var_c), color="C4", alpha=0.3
        )
        ax.plot(p_ln, mean, color="C4", lw=2, label="GMR mean")
        for s in (-3, 3):
            ax.plot(p_ln, mean + s * np.sqrt(var_t), color="C4", ls="--", lw=1)
        ax.plot([], [], color="C4", alpha=0.3, lw=6, label="3 sigma, Calinon variance")
        ax.plot([], [], color="C4", ls="--", label="3 sigma, total variance")
        ax.set_title(f"({'def'[j]}) {CLASS_LONG_NAMES[c]}: GMR", fontsize=10)
        ax.set_xlabel("p_ln [m]")
        ax.legend(loc="lower left" if c == "L" else "upper left", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("p_lt [m]")
    return _save(
        fig, "Fig. 4: class GMMs and GMRs learned on BIWI ETH (4.8 s paths, human frame)", out
    )


def calibration_figure(hotel, models, out: Path):
    import matplotlib.pyplot as plt

    horizons = np.round(np.arange(0.5, 4.51, 0.25), 2)
    w = calibration_windows(hotel, horizons=horizons)
    p = w.future_hf
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    styles = {"sm_paper": ("paper SM", "C1"), "sm_calibrated": ("calibrated SM", "C0")}
    for key, (label, color) in styles.items():
        cov, half = cal.band_coverage(models[key], p)
        axes[0].plot(horizons, 100 * cov, "o-", color=color, label=label)
        axes[1].plot(horizons, half, "o-", color=color, label=f"{label}: 3 sigma (median)")
    axes[0].axhline(95, color="k", ls=":", lw=1, label="95%")
    axes[0].axvspan(1, 4, color="0.9", zorder=0)
    axes[0].set_xlabel("horizon [s]")
    axes[0].set_ylabel("coverage of the 3-sigma band [%]")
    axes[0].set_title("(a) Hotel: true positions inside the band", fontsize=10)
    axes[0].legend(fontsize=8)
    q = np.abs(p[..., 1])
    for pct, ls in ((95, "--"), (99, ":")):
        axes[1].plot(
            horizons, np.percentile(q, pct, axis=0), ls, color="k", label=f"observed |p_lt|, p{pct}"
        )
    axes[1].plot(horizons, np.median(q, axis=0), "-", color="0.5", label="observed |p_lt|, median")
    axes[1].set_xlabel("horizon [s]")
    axes[1].set_ylabel("lateral spread [m]")
    axes[1].set_title("(b) predicted half-width vs observed lateral offsets", fontsize=10)
    axes[1].legend(fontsize=8)
    sel = np.isin(horizons, EVAL_HORIZONS)
    for i in np.nonzero(sel)[0]:
        axes[2].plot(p[:, i, 0], p[:, i, 1], ".", ms=2.5, label=f"{horizons[i]:g} s")
    x = np.linspace(0.01, float(np.percentile(p[..., 0], 99.5)), 200)
    for key, (label, color) in styles.items():
        s = 3 * np.sqrt(np.asarray(models[key].lateral_variance(x)))
        axes[2].plot(x, s, color=color, label=f"{label} +-3 sigma")
        axes[2].plot(x, -s, color=color)
    axes[2].set_ylim(-4, 4)
    axes[2].set_xlabel("true p_ln [m]")
    axes[2].set_ylabel("true p_lt [m]")
    axes[2].set_title(f"(c) Hotel, {len(w)} walking windows", fontsize=10)
    axes[2].legend(fontsize=7, ncol=2, markerscale=3)
    for ax in axes:
        ax.grid(alpha=0.3)
    return _save(fig, "SM calibration: trained on ETH, checked on Hotel", out)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: write the three figures; 0 on success."""
    parser = argparse.ArgumentParser(
        prog="python -m hrdanger.datasets.figures",
        description="Model figures (paper Fig. 1, Fig. 4).",
    )
    parser.add_argument("--data-dir", default=None, help="BIWI folder (default: $HRDANGER_DATA)")
    parser.add_argument("--models", default=None, help="models folder (default: the package's)")
    parser.add_argument("--out", default="docs/figures", help="output folder")
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    with jax.enable_x64(True):  # the models as fitted, in float64
        try:
            root = data_dir(args.data_dir)
            models = load_models(args.models)
            eth, hotel = load_biwi("eth", root), load_biwi("hotel", root)
        except (ValueError, FileNotFoundError) as e:
            print(f"hrdanger.datasets.figures: {e}", file=sys.stderr)
            return 2
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        for p in (
            fig1(eth, models, out / "fig1_rollouts.png"),
            fig4(eth, models, out / "fig4_gmm_gmr.png"),
            calibration_figure(hotel, models, out / "calibration.png"),
        ):
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
