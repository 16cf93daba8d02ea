"""The paper's simulation figures from this project's runs (method §10).

- Fig. 2b (``fig2b.png``): clearance over time in one crossing, danger-aware (SM) against
  length-only: the centre-to-centre distance from the robot to the pedestrian the length-only
  robot came closest to.
- Fig. 3 (``fig3.png``): three instants of the danger-aware run, the robot's path over the camera
  frame through the homography (top) and the RRTX tree with the path in world coordinates
  (bottom).

The crossing shown is picked by a rule fixed before looking at the danger-aware result: among the
pairs where the length-only run reached the goal, the one where it came closest to a pedestrian.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.constants import TICK
from planner.sim import simulation
from planner.sim.metrics import INTIMATE, PERSONAL
from planner.sim.viewer import closed_rectangles

SNAPSHOT_TIMES = (0.7, 1.5, 2.1)  # s, the instants of the paper's Fig. 3


class SnapshotObserver:
    """Keeps the tree, the plan and the pedestrians at the ticks nearest to ``times``."""

    def __init__(self, times=SNAPSHOT_TIMES, dt: float = TICK):
        self.ticks = {int(round(t / dt)): t for t in times}
        self.shots: list[dict] = []

    def start(self, scene, config, planner, model) -> None:
        pass

    def tick(self, state, planner) -> None:
        if state.k not in self.ticks:
            return
        if hasattr(planner, "snapshot"):
            snap = planner.snapshot()
            states = np.asarray(snap["states"])
            parent = np.asarray(snap["parent"])
        else:  # a navigator without a graph
            states, parent = np.zeros((0, 2)), np.zeros(0, dtype=int)
        has = parent >= 0
        self.shots.append(
            {
                "t": state.t,
                "robot": state.robot.copy(),
                "plan": state.plan.copy(),
                "tree": np.stack([states[has, :2], states[parent[has], :2]], axis=1),
                "peds": state.ped_pose[state.sensed].copy(),
                "others": state.ped_pose[~state.sensed].copy(),
            }
        )

    def end(self, result) -> None:
        pass


def pick_crossing(rows: list[dict]) -> int | None:
    """The pair shown in the figures (module docstring), or ``None`` without a candidate."""
    best, best_c = None, np.inf
    for r in rows:
        c = r.get("min_clearance_center")
        if r["cost"] == "length" and r.get("success") and c is not None and c < best_c:
            best, best_c = int(r["pair"]), float(c)
    return best


def _draw_static(ax, scene, **kw) -> None:
    from matplotlib.patches import Circle
    from matplotlib.patches import Polygon as MplPolygon

    for p in scene.polygons:
        ax.add_patch(MplPolygon(p, closed=True, fc="0.6", ec="0.3", **kw))
    for x, y, r in np.asarray(scene.circles).reshape(-1, 3):
        ax.add_patch(Circle((x, y), r, fc="0.6", ec="0.3", **kw))


def fig2b(length_result, danger_result, path: Path) -> Path:
    """Clearance over time of two runs of one crossing to the pedestrian the length-only robot
    came closest to (the paper's Fig. 2b); both runs share start, goal, t0 and seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d_len = np.linalg.norm(length_result.ped_pose[..., :2] - length_result.xy[:, None], axis=2)
    col = int(np.nanargmin(np.where(np.isnan(d_len), np.inf, d_len)) % d_len.shape[1])
    ped = int(length_result.ped_ids[col])
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    for res, label, color in (
        (danger_result, "danger index cost (SM)", "tab:blue"),
        (length_result, "path length only", "tab:red"),
    ):
        cols = np.nonzero(res.ped_ids == ped)[0]
        if cols.size == 0:
            continue
        d = np.linalg.norm(res.ped_pose[:, cols[0], :2] - res.xy, axis=1)
        ax.plot(res.t, d, color=color, label=f"{label}: min {np.nanmin(d):.2f} m")
    for zone, name, ls in ((INTIMATE, "intimate", ":"), (PERSONAL, "personal", "--")):
        ax.axhline(zone, color="0.5", ls=ls, lw=1)
        label = f"{name} {zone:g} m"
        ax.text(0.02, zone + 0.02, label, transform=ax.get_yaxis_transform(), fontsize=7)
    cfg = length_result.config
    ax.set_title(
        f"Robot-pedestrian distance, pedestrian {ped}; BIWI Hotel t0 = {cfg.t0:.1f} s",
        fontsize=9,
    )
    ax.set_xlabel("time since the start of the run (s)")
    ax.set_ylabel("centre distance (m)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def fig3(scene, shots: list[dict], config, path: Path) -> Path:
    """Snapshots of the path over the camera frame (top) and of the tree (bottom), Fig. 3."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(shots)
    fig, axes = plt.subplots(2, n, figsize=(4.2 * n, 7.0), squeeze=False)
    to_px = scene.world_to_image
    start, goal = np.asarray(config.start), np.asarray(config.goal)
    for j, shot in enumerate(shots):
        top, bottom = axes[0, j], axes[1, j]
        if scene.reference_image is not None and to_px is not None:
            top.imshow(scene.reference_image)
            plan = to_px(shot["plan"][:, :2]) if len(shot["plan"]) else np.zeros((0, 2))
            top.plot(plan[:, 0], plan[:, 1], color="red", lw=2)
            for rect in closed_rectangles(shot["peds"]):
                px = to_px(rect)
                top.plot(px[:, 0], px[:, 1], color="orange", lw=1.5)
            r = to_px(shot["robot"][None])[0]
            top.plot(*r, "o", color="red", ms=6)
            s, g = to_px(start[None])[0], to_px(goal[None])[0]
            top.plot(*s, "D", color="yellow", ms=8, mec="k")
            top.plot(*g, "D", color="lime", ms=8, mec="k")
            top.set_axis_off()
        top.set_title(f"t = {shot['t']:.1f} s", fontsize=10)
        # World coordinates in the camera's orientation: y across, x down.
        from matplotlib.collections import LineCollection

        tree = shot["tree"][..., ::-1]
        bottom.add_collection(LineCollection(tree, colors="0.55", linewidths=0.3))
        if len(shot["plan"]):
            bottom.plot(shot["plan"][:, 1], shot["plan"][:, 0], color="red", lw=2)
        for rect in closed_rectangles(shot["peds"]):
            bottom.fill(rect[:, 1], rect[:, 0], color="orange")
        for rect in closed_rectangles(shot["others"]):
            bottom.fill(rect[:, 1], rect[:, 0], color="0.7")
        for p in scene.polygons:
            q = np.concatenate([p, p[:1]])
            bottom.fill(q[:, 1], q[:, 0], color="0.35")
        for x, y, rad in np.asarray(scene.circles).reshape(-1, 3):
            a = np.linspace(0, 2 * np.pi, 40)
            bottom.fill(y + rad * np.sin(a), x + rad * np.cos(a), color="0.35")
        bottom.plot(shot["robot"][1], shot["robot"][0], "o", color="red", ms=6)
        bottom.plot(start[1], start[0], "D", color="gold", ms=8, mec="k")
        bottom.plot(goal[1], goal[0], "D", color="limegreen", ms=8, mec="k")
        x0, x1, y0, y1 = scene.bounds
        bottom.set_xlim(y0, y1)
        bottom.set_ylim(x1, x0)
        bottom.set_aspect("equal")
        bottom.set_xlabel("world y (m)")
        bottom.set_ylabel("world x (m)")
    fig.suptitle(
        f"Danger-aware RRTX (SM), BIWI Hotel t0 = {config.t0:.1f} s: path over the camera frame "
        "and the tree",
        fontsize=10,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def experiment_figures(scene, rows: list[dict], fig_dir: Path, n_init: int = 2000) -> list[Path]:
    """Re-runs the picked crossing (length-only and SM) and draws Fig. 2b and Fig. 3."""
    pair = pick_crossing(rows)
    if pair is None:
        return []
    r = next(r for r in rows if int(r["pair"]) == pair and r["cost"] == "length")
    common = dict(
        start=(r["start_x"], r["start_y"]),
        goal=(r["goal_x"], r["goal_y"]),
        t0=r["t0"],
        seed=int(r["seed"]),
        n_init=n_init,
    )
    tl = max(float(row["time_to_goal"] or 0.0) for row in rows if int(row["pair"]) == pair)
    common["time_limit"] = max(5.0, min(25.0, tl + 1.0))
    length = simulation.simulate(scene, simulation.RunConfig(cost="length", **common))
    shots = SnapshotObserver()
    danger = simulation.simulate(
        scene, simulation.RunConfig(cost="danger", model="sm", **common), observer=shots
    )
    return [
        fig2b(length, danger, Path(fig_dir) / "fig2b.png"),
        fig3(scene, shots.shots, danger.config, Path(fig_dir) / "fig3.png"),
    ]
