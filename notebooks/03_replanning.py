# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 03 · Replanning among people
#
# The paper's robot replans every 0.1 s with RRTX (Otte & Frazzoli 2016) in space-time, with
# the danger-aware edge cost `|b - a| (1 + PDI)` of the people it senses (method §7, §8). This
# notebook runs one short simulation of method §10 through the Python API of the `planner`
# package, plots its metrics, and saves a [rerun](https://rerun.io) recording of it.
#
# The scene is the embedded **sidewalk** (`planner.sim.scenes.sidewalk`): a synthetic 7 m x 14 m
# sidewalk with the furniture of the BIWI Hotel scene (a bench and three 0.2 m poles) and seeded
# pedestrian streams, so no dataset is needed. Every tick (method §10):
#
# 1. the robot senses the pedestrians whose centre is within 4 m;
# 2. their 0.5 m x 0.3 m rectangles block the space-time graph until the next observation, and the
#    danger cost of every edge near their future regions is recomputed in one batched call of
#    `hd.edge_costs`; RRTX propagates the cost changes and reduces its queue;
# 3. the robot moves 0.1 s along its current path, at most 2 m/s.
#
# Pedestrians replay their tracks and do not react to the robot.

# %%
import tempfile
import time
from pathlib import Path

import jax
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle, Rectangle
from matplotlib.patches import Polygon as PolygonPatch

import hrdanger as hd
from planner.sim.metrics import INTIMATE, PERSONAL, rectangle_surface_distance
from planner.sim.scenes import sidewalk
from planner.sim.simulation import RunConfig, simulate
from planner.sim.viewer import DangerField, RerunViewer, closed_rectangles

plt.rcParams.update({"figure.dpi": 80, "savefig.dpi": 80, "font.size": 10})
T_START = time.perf_counter()

# %% [markdown]
# ## 1. The scene and the run
#
# `RunConfig` holds one run: start and goal (the scene's defaults cross the sidewalk diagonally
# through a gap in the line of poles, about 13 m), the start time on the scene clock (20 s, when
# the streams have filled the sidewalk), the cost (`"danger"`, or `"length"` for the baseline)
# and the motion model of the danger (`"sm"`, the paper's SM of method §2). We grow 1,500 nodes
# before the start and keep the run short: a 10 s time limit.
#
# The `RerunViewer` observer streams every tick to an `.rrd` file in a temporary folder.

# %%
scene = sidewalk(seed=0)
config = RunConfig(cost="danger", model="sm", seed=0, n_init=1500, time_limit=10.0)
print(
    f"scene {scene.name}: bounds {scene.bounds}, {len(scene.crowd.ids)} pedestrians in "
    f"{scene.crowd.t_last:.0f} s, start {scene.start}, goal {scene.goal}, t0 = {scene.t0} s"
)

out_dir = Path(tempfile.mkdtemp(prefix="hrdanger-replanning-"))
rrd = out_dir / "replanning.rrd"
tic = time.perf_counter()
result = simulate(scene, config, observer=RerunViewer("save", path=rrd))
print(
    f"simulated {result.t[-1]:.1f} s in {time.perf_counter() - tic:.1f} s of wall time "
    f"(graph grown in {result.grow_s:.2f} s); outcome: {result.outcome}"
)

# %% [markdown]
# ## 2. Metrics (method §10)
#
# `result.metrics` holds the metrics of method §10 (after SocNavBench, SEAN 2.0 and HuNavSim):
# success and time to goal, path length and its ratio to the straight line, clearance to the
# pedestrians (centre to centre, and surface to surface: robot disc to rectangle), collisions,
# time in the intimate (< 0.45 m) and personal (< 1.2 m) zones, time not moving, heading
# change, path irregularity, jerk, switches of the side on which the plan passes a pedestrian,
# and the planning time per tick. The first ticks include XLA compilations of the engine's
# kernels (one per padded batch size), which is what the maximum tick time shows.

# %%
for name, value in result.metrics_json().items():
    if isinstance(value, float):
        value = f"{value:.3f}"
    print(f"{name:24s} {value}")

# %% [markdown]
# ## 3. The path over the scene
#
# World `y` runs across the figure and world `x` down it, as in the BIWI camera frame and the
# rerun view. The robot's trajectory is coloured by time; the pedestrians' tracks during the run
# are thin lines, with their rectangles at the start (light) and the end (dark) of the run; the
# dashed line is the plan the robot held 2 s into the run.


# %%
def yx(points):
    """World (x, y) -> plot coordinates (y across, x down)."""
    p = np.asarray(points)
    return np.stack([p[..., 1], p[..., 0]], -1)


def draw_scene(ax):
    x0, x1, y0, y1 = scene.bounds
    ax.add_patch(
        PolygonPatch(yx([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), fc="0.97", ec="0.5", zorder=0.2)
    )
    for poly in scene.polygons:
        ax.add_patch(PolygonPatch(yx(poly), fc="0.6", ec="0.3", zorder=2))
    for x, y, r in scene.circles:
        ax.add_patch(Circle((y, x), r, fc="0.6", ec="0.3", zorder=2))
    ax.plot(*yx(result.config.start), "s", color="gold", mec="k", ms=9, label="start")
    ax.plot(*yx(scene.goal), "*", color="tab:green", mec="k", ms=14, label="goal")
    ax.set(
        xlim=(y0 - 0.3, y1 + 0.3),
        ylim=(x1 + 0.3, x0 - 0.3),
        aspect="equal",
        xlabel="world y (m)",
        ylabel="world x (m)",
    )


def draw_pedestrians(ax, poses, **kw):
    for rect in closed_rectangles(poses):
        ax.add_patch(PolygonPatch(yx(rect[:-1]), zorder=3, **kw))


fig, ax = plt.subplots(figsize=(13, 6.5))
draw_scene(ax)
ped = result.ped_pose  # (T, P, 3), NaN while absent
for j in range(ped.shape[1]):
    ok = np.isfinite(ped[:, j, 0])
    ax.plot(*yx(ped[ok, j, :2]).T, color="tab:blue", lw=0.8, alpha=0.6)
first = np.isfinite(ped[0, :, 0])
last = np.isfinite(ped[-1, :, 0])
draw_pedestrians(ax, ped[0, first], fc="lightsteelblue", ec="tab:blue", alpha=0.8)
draw_pedestrians(ax, ped[-1, last], fc="tab:blue", ec="navy")
ax.add_patch(
    Rectangle((0, 0), 0, 0, fc="lightsteelblue", ec="tab:blue", label="pedestrians, t = 0")
)
ax.add_patch(
    Rectangle(
        (0, 0), 0, 0, fc="tab:blue", ec="navy", label=f"pedestrians, t = {result.t[-1]:.1f} s"
    )
)
k_plan = int(round(2.0 / config.dt))
if len(result.plans[k_plan]):
    ax.plot(
        *yx(result.plans[k_plan][:, :2]).T,
        "--",
        color="tab:red",
        lw=1.5,
        label=f"plan at t = {result.t[k_plan]:.1f} s",
    )
pts = yx(result.xy)
seg = np.stack([pts[:-1], pts[1:]], axis=1)
lc = LineCollection(seg, array=result.t[:-1], cmap="plasma", linewidths=3)
ax.add_collection(lc)
fig.colorbar(lc, ax=ax, shrink=0.7, label="run time (s)")
ax.legend(loc="lower right", fontsize=9)
ax.set_title(f"robot trajectory ({result.outcome} after {result.t[-1]:.1f} s) and pedestrians")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 4. Clearance and speed over time
#
# Clearance to the nearest pedestrian in the scene (ground truth, sensed or not), centre to
# centre and surface to surface, with Hall's intimate and personal zones (centre-to-centre,
# method §10); the robot's speed, with its maximum of 2 m/s; and the planning time of every tick
# (method §13's real-time budget is 100 ms at 10 Hz).

# %%
n_t = len(result.t)
centre = np.full(n_t, np.inf)
surface = np.full(n_t, np.inf)
for k in range(n_t):
    ok = np.isfinite(ped[k, :, 0])
    if ok.any():
        centre[k] = np.min(np.linalg.norm(ped[k, ok, :2] - result.xy[k], axis=1))
        surface[k] = np.min(
            rectangle_surface_distance(result.xy[k][None], ped[k, ok], config.robot_radius)
        )
speed = np.linalg.norm(result.velocity, axis=1)

fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
ax = axes[0]
ax.plot(result.t, centre, label="centre to centre")
ax.plot(result.t, surface, label="surface to surface")
ax.axhspan(0, INTIMATE, color="tab:red", alpha=0.12, label=f"intimate zone (< {INTIMATE} m)")
ax.axhspan(
    INTIMATE, PERSONAL, color="tab:orange", alpha=0.1, label=f"personal zone (< {PERSONAL} m)"
)
ax.set(ylabel="clearance (m)", ylim=(0, None), title="clearance to the nearest pedestrian")
ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
ax = axes[1]
ax.step(result.t, speed, where="post")
ax.axhline(config.v_max, color="0.5", ls=":", label="v_max")
ax.set(ylabel="speed (m/s)", ylim=(0, config.v_max * 1.15), title="robot speed")
ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
ax = axes[2]
ax.semilogy(result.t, result.tick_ms, ".-", lw=0.8)
ax.axhline(100, color="tab:red", ls=":", label="100 ms (10 Hz)")
ax.set(xlabel="run time (s)", ylabel="ms", title="planning time per tick (first ticks compile)")
ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 5. Snapshots: the danger field the planner sees
#
# At three moments, the union danger field `1 - prod_h (1 - DI_h)` of the sensed pedestrians
# (method §5, the SM danger index on a 0.1 m grid, `planner.sim.viewer.DangerField`, as in the rerun
# recording), their future regions (dashed, `hd.future_region`, 4 s), their rectangles, the
# robot with its 4 m sensor range and the plan it holds. Unsensed pedestrians are grey. The field
# is drawn everywhere, but the planner's edge costs use it only inside the regions (method §5): far
# ahead of a person the SM's wedge still shows a danger of 0.1-0.2 that no edge cost sees.

# %%
sm = hd.StochasticModel()  # the run's model: the paper's SM
field = DangerField(sm, scene.bounds, cell=0.1)
regions_of = jax.jit(lambda poses: hd.future_region(sm, poses))


def future_regions(poses, pad=8):
    """World-frame regions of ``poses (H, 3)``, padded to a fixed count (one compilation)."""
    padded = np.zeros((max(pad, len(poses)), 3))
    padded[: len(poses)] = poses
    return np.asarray(regions_of(padded))[: len(poses)]


x0, x1, y0, y1 = scene.bounds
snap_times = [1.0, 4.0, 7.0]
danger_cmap = plt.get_cmap("magma_r").copy()
danger_cmap.set_bad(alpha=0.0)  # no danger: the map shows through
fig, axes = plt.subplots(3, 1, figsize=(11, 13), layout="constrained")
for ax, ts in zip(axes, snap_times):
    k = min(int(round(ts / config.dt)), n_t - 1)
    present = np.isfinite(ped[k, :, 0])
    sensed = result.sensed[k] & present
    f = field(ped[k, sensed])  # (rows along y, cols along x)
    draw_scene(ax)
    # DangerField rows run along y and columns along x; the plot shows y across: transpose.
    im = ax.imshow(
        np.ma.masked_less(f.T, 1e-3),
        extent=[y0, y1, x1, x0],
        origin="upper",
        cmap=danger_cmap,
        vmin=0,
        vmax=1,
        alpha=0.8,
        interpolation="nearest",
        zorder=0.5,
    )
    for poly in future_regions(ped[k, sensed]):
        ax.add_patch(PolygonPatch(yx(poly), fc="none", ec="tab:blue", ls="--", lw=1, zorder=2.5))
    draw_pedestrians(ax, ped[k, sensed], fc="tab:orange", ec="k")
    draw_pedestrians(ax, ped[k, present & ~result.sensed[k]], fc="0.7", ec="0.4")
    ax.add_patch(Circle(yx(result.xy[k]), config.robot_radius, fc="tab:red", ec="k", zorder=5))
    ax.add_patch(
        Circle(yx(result.xy[k]), config.sensor_radius, fc="none", ec="tab:red", ls=":", zorder=5)
    )
    if len(result.plans[k]):
        ax.plot(*yx(result.plans[k][:, :2]).T, "-", color="tab:red", lw=1.5)
    ax.set_title(f"t = {result.t[k]:.1f} s")
fig.colorbar(im, ax=axes, shrink=0.5, label="danger index (union over sensed people)")
plt.show()

# %% [markdown]
# ## 6. The rerun recording
#
# The recording holds the whole run on the `sim_time` timeline: the map, the pedestrians and their
# future regions, the danger heat map, the RRTX tree and graph, the plan, the robot and its
# trace, and the clearance and tick-time plots. Open it with the rerun viewer that comes with
# `rerun-sdk` (the command below). `rr.notebook_show()` can embed the viewer in a live notebook
# instead; it needs the `rerun-notebook` package (`pip install "rerun-sdk[notebook]"`) and a
# browser, and it blocks until the embedded viewer has loaded, so it is not used here: this
# notebook runs headless in the tests and stays small on disk.

# %%
print(f"recording: {rrd} ({rrd.stat().st_size / 1e6:.1f} MB)")
print(f"open it with:  rerun {rrd}")

# %%
print(f"notebook ran in {time.perf_counter() - T_START:.1f} s")
