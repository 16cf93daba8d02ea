"""The figures of ``hrnav benchmark`` (``DIR/figures/``), drawn from its results files.

- ``SCENE_metrics.png``: a metric-by-planner chart, one panel per metric of :data:`CHART`,
  bars per planner for each pedestrian mode with their 95 % Student-t intervals, cut at the
  range the metric can take (:data:`DOMAIN`: with a few pairs the t interval of a share can
  reach far below 0 and above 1).
- ``SCENE_trajectories.png``: the runs of pair 0 of the first seed (the rule fixed before any
  result: the first scenario), one panel per pedestrian mode: the map (bounds, obstacles), the
  people's recorded tracks during the run (grey), start, goal and each planner's path.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from planner.app.experiment import mean_ci

__all__ = [
    "CHART",
    "DOMAIN",
    "write_figures",
    "metric_chart",
    "trajectory_overlay",
    "overlay_row",
    "clipped_errors",
]

#: The metrics charted, with their axis labels.
CHART = (
    ("success", "success (share)"),
    ("collisions_robot_on_person", "robot-on-person collisions"),
    ("collisions_person_on_robot", "person-on-robot collisions"),
    ("min_distance", "min. distance (m)"),
    ("danger_frequency", "danger frequency"),
    ("personal_intrusions", "personal-space share"),
    ("path_length_ratio", "path length ratio"),
    ("time_to_goal", "time to goal (s)"),
)
MODE_COLOURS = {"replay": "#4c72b0", "reactive": "#dd8452"}
#: The values each charted metric can take, ``(low, high)`` (``None``: unbounded).
DOMAIN = {
    "success": (0.0, 1.0),
    "collisions_robot_on_person": (0.0, None),
    "collisions_person_on_robot": (0.0, None),
    "min_distance": (None, None),  # negative when the robot overlaps a person
    "danger_frequency": (0.0, 1.0),
    "personal_intrusions": (0.0, 1.0),
    "path_length_ratio": (0.0, None),
    "time_to_goal": (0.0, None),
}


def clipped_errors(means, halves, domain) -> np.ndarray:
    """The ``(2, n)`` lower and upper error-bar lengths of ``means ± halves`` cut at
    ``domain = (low, high)``."""
    means, halves = np.asarray(means, float), np.asarray(halves, float)
    lo, hi = domain
    low = means - halves if lo is None else np.maximum(means - halves, lo)
    high = means + halves if hi is None else np.minimum(means + halves, hi)
    return np.stack([np.maximum(means - low, 0.0), np.maximum(high - means, 0.0)])


def _value(r, m) -> float:
    v = r.get(m)
    return math.nan if v is None else float(v)


def metric_chart(rows: list[dict], scene: str, path: Path) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r["scene"] == scene and r.get("outcome") not in (None, "error")]
    if not rows:
        return None
    planners = sorted({r["planner"] for r in rows}, key=_planner_order)
    modes = [m for m in MODE_COLOURS if any(r["pedestrians"] == m for r in rows)]
    fig, axes = plt.subplots(2, 4, figsize=(16, 7), constrained_layout=True)
    x = np.arange(len(planners))
    width = 0.8 / max(len(modes), 1)
    for ax, (metric, label) in zip(axes.ravel(), CHART):
        for k, mode in enumerate(modes):
            means, halves = [], []
            for p in planners:
                v = [
                    _value(r, metric)
                    for r in rows
                    if r["planner"] == p and r["pedestrians"] == mode
                ]
                mean, half, _ = mean_ci(np.array(v))
                means.append(mean)
                halves.append(0.0 if not math.isfinite(half) else half)
            ax.bar(
                x + (k - (len(modes) - 1) / 2) * width,
                means,
                width,
                yerr=clipped_errors(means, halves, DOMAIN.get(metric, (None, None))),
                capsize=2,
                color=MODE_COLOURS[mode],
                label=mode,
            )
        low = DOMAIN.get(metric, (None, None))[0]
        if low is not None:  # an all-zero panel would otherwise span negative values
            ax.set_ylim(bottom=low)
        ax.set_title(label, fontsize=10)
        ax.set_xticks(x, planners, rotation=45, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes.ravel()[0].legend(title="pedestrians", fontsize=8)
    fig.suptitle(f"{scene}: mean and 95 % interval per planner ({len(rows)} runs)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _planner_order(name: str) -> tuple:
    order = (
        "rrtx-sm",
        "rrtx-gmr",
        "rrtx-gmm",
        "rrtx-gmm-line",
        "rrtx-length",
        "rrtx-cv",
        "social-force",
        "orca",
    )
    return (order.index(name) if name in order else len(order), name)


def overlay_row(rows: list[dict], scene: str, seed: int) -> dict | None:
    """The row whose scenario (start, goal, ``t0``) the overlay draws: pair 0 of ``seed``, the
    seed of the kept trajectories (any planner and mode: they share the scenario)."""
    return next(
        (
            r
            for r in rows
            if r["scene"] == scene
            and int(r["pair"]) == 0
            and int(r["seed"]) == seed
            and r.get("t0") is not None
        ),
        None,
    )


def trajectory_overlay(rows: list[dict], scene_obj, traj_dir: Path, path: Path) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scene = scene_obj.name
    files = sorted(traj_dir.glob("*.csv")) if traj_dir.exists() else []
    if not files:
        return None
    runs, seeds = {}, set()
    for f in files:
        mode, planner, tag = f.stem.split("__")  # tag: p{pair}s{seed}
        runs[(mode, planner)] = np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2)
        seeds.add(int(tag.split("s")[1]))
    modes = [m for m in MODE_COLOURS if any(k[0] == m for k in runs)]
    first = overlay_row(rows, scene, min(seeds))
    fig, axes = plt.subplots(1, len(modes), figsize=(6.5 * len(modes), 6.5), squeeze=False)
    cmap = plt.get_cmap("tab10")
    planners = sorted({k[1] for k in runs}, key=_planner_order)
    x0, x1, y0, y1 = scene_obj.bounds
    for ax, mode in zip(axes[0], modes):
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", lw=0.8))
        for poly in scene_obj.polygons:
            ax.fill(poly[:, 0], poly[:, 1], color="0.4")
        for cx, cy, cr in np.asarray(scene_obj.circles).reshape(-1, 3):
            ax.add_patch(plt.Circle((cx, cy), cr, color="0.4"))
        if first is not None:
            c = scene_obj.crowd
            t0, limit = float(first["t0"]), float(first["time_limit"] or 20.0)
            for i in range(len(c.ids)):
                k0, n = c.k0[i], c.length[i]
                ks = np.arange(k0, k0 + n)
                sel = (ks * c.dt >= t0) & (ks * c.dt <= t0 + limit)
                if np.any(sel):
                    xy = c.xy[c.offset[i] : c.offset[i] + n][sel]
                    ax.plot(xy[:, 0], xy[:, 1], color="0.75", lw=0.8, zorder=1)
            ax.plot(first["start_x"], first["start_y"], "ko", ms=7, zorder=4)
            ax.plot(first["goal_x"], first["goal_y"], "k*", ms=12, zorder=4)
        for j, planner in enumerate(planners):
            tr = runs.get((mode, planner))
            if tr is not None:
                ax.plot(tr[:, 1], tr[:, 2], color=cmap(j % 10), lw=1.8, label=planner, zorder=3)
        ax.set_aspect("equal")
        ax.set_title(f"{mode} pedestrians")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(f"{scene}: pair 0, every planner (grey: the people's recorded tracks)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_figures(rows: list[dict], scene_objs: dict, out_dir: Path) -> list[Path]:
    """Both figures for every scene of ``scene_objs`` into ``out_dir/figures``."""
    out = []
    for name, scene in scene_objs.items():
        fig_dir = Path(out_dir) / "figures"
        p = metric_chart(rows, name, fig_dir / f"{name}_metrics.png")
        q = trajectory_overlay(
            rows, scene, Path(out_dir) / "trajectories" / name, fig_dir / f"{name}_trajectories.png"
        )
        out += [x for x in (p, q) if x is not None]
    return out
