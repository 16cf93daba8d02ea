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
# # 04 · The navigator: a robot's control loop among hand-made walkers
#
# `planner.Navigator` is what a robot with its own perception calls once per control tick:
# `step(t, robot_xy, humans_xytheta, obstacles=None)` takes what the robot senses now and
# returns the velocity command `(vx, vy)` to hold until the next tick (at most 2 m/s).
# `set_goal` hands it a new goal while it moves, `path()` returns the plan it follows (rows
# `(x, y, t)`, times on the caller's clock) and `reached` says whether it has arrived. No scene
# and no dataset are involved; the simulation of notebook 03 drives the same object.
#
# Behind it is RRTX in space-time (method §8) over a window of 30 s that moves with the robot:
# the nodes in the robot's past are retired and their storage reused, so the navigator runs as
# long as the robot does, in bounded memory and bounded time per tick. Here: a 10 m x 10 m room
# with a table, three people walking back and forth, a robot sent to one corner after another,
# and a screen that nobody told it about.

# %%
import time

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle
from matplotlib.patches import Polygon as PolygonPatch

import hrdanger as hd
from planner import DangerCost, Disc, Navigator, Polygon
from planner.obstacles import human_rect_vertices, point_segment_distance, points_in_collision

plt.rcParams.update({"figure.dpi": 80, "savefig.dpi": 80, "font.size": 10})
T_START = time.perf_counter()

# %% [markdown]
# ## 1. The room, the walkers, the navigator
#
# The walkers are hand-made: each walks back and forth along a line at its own speed, with its
# heading along the way it goes. The table is on the robot's map (`obstacles` of the
# constructor); the screen is not: the robot senses it only when it comes within 4 m, and from
# then on passes it to `step(..., obstacles=[screen])`.


# %%
LINES = [
    ((1.0, 7.5), (9.0, 7.5), 1.2),
    ((7.0, 1.0), (7.0, 9.0), 1.0),
    ((1.5, 2.5), (8.0, 5.0), 1.3),
]


def walkers(t: float) -> np.ndarray:
    """Three people (x, y, heading) walking back and forth along their lines."""
    out = []
    for (ax, ay), (bx, by), speed in LINES:
        a, b = np.array([ax, ay]), np.array([bx, by])
        length = np.linalg.norm(b - a)
        s = (speed * t) % (2 * length)
        forward = s <= length
        p = a + (b - a) * (s if forward else 2 * length - s) / length
        d = (b - a) if forward else (a - b)
        out.append([p[0], p[1], np.arctan2(d[1], d[0])])
    return np.array(out)


table = Disc((4.5, 4.0), 0.8)
screen = Polygon([(2.0, 5.6), (3.6, 5.6), (3.6, 5.8), (2.0, 5.8)])  # not on the map
bounds = ((0.0, 10.0), (0.0, 10.0))
goals = [(9.0, 9.0), (1.0, 9.0), (9.0, 1.0), (1.0, 1.0)]

tic = time.perf_counter()
nav = Navigator(
    bounds,
    [table],
    goal=goals[0],
    cost=DangerCost(hd.StochasticModel()),
    nodes=800,
    seed=0,
    start=(1.0, 1.0),
    max_humans=3,  # the kernels of every human bucket up to 3 people compile now
)
print(
    f"navigator ready in {time.perf_counter() - tic:.1f} s: {nav.graph_nodes} nodes, "
    f"a {nav.space.horizon:g} s window"
)

# %% [markdown]
# ## 2. The control loop
#
# One call a tick, 0.1 s apart, for a minute of the robot's time. When it reaches a goal, the
# next corner is handed over (`set_goal` re-roots the graph at once, keeping its nodes and edges).
# The robot executes each command exactly, as a simulated robot does.

# %%
dt = 0.1
robot = np.array([1.0, 1.0])
known_screen = False
log = {"t": [], "xy": [], "v": [], "nodes": [], "ms": [], "goal": [], "plans": {}}
k_goal, arrivals = 0, []
for k in range(600):
    t = round(k * dt, 9)
    if not known_screen:  # the screen comes into view within 4 m of its nearest edge
        edges = screen.vertices, np.roll(screen.vertices, -1, axis=0)
        known_screen = bool(point_segment_distance(robot, *edges).min() <= 4.0)
    tic = time.perf_counter()
    v = nav.step(t, robot, walkers(t), obstacles=[screen] if known_screen else [])
    log["ms"].append(1e3 * (time.perf_counter() - tic))
    log["t"].append(t)
    log["xy"].append(robot.copy())
    log["v"].append(v)
    log["nodes"].append(nav.graph_nodes)
    log["goal"].append(k_goal % len(goals))
    plan = nav.path()
    if (k >= 40 and not log["plans"]) or (k >= 300 and len(log["plans"]) == 1):
        if len(plan) >= 2:  # (a plan, not the robot standing at a goal or waiting)
            log["plans"][k] = plan
    if nav.reached:
        arrivals.append(t)
        k_goal += 1
        nav.set_goal(goals[k_goal % len(goals)])
    robot = robot + dt * v
xy, vel = np.array(log["xy"]), np.array(log["v"])
print(
    f"{len(arrivals)} goals reached in {log['t'][-1]:.0f} s; fastest command "
    f"{np.linalg.norm(vel, axis=1).max():.3f} m/s; tick median {np.median(log['ms']):.1f} ms, "
    f"p95 {np.percentile(log['ms'], 95):.1f} ms; nodes {min(log['nodes'])}-{max(log['nodes'])}"
)
inside = points_in_collision(xy, [table, screen], nav.robot_radius)
print(f"ticks with the robot touching the table or the screen: {int(inside.sum())}")

# %% [markdown]
# ## 3. Where it went
#
# The robot's path coloured by time, the walkers' lines, the table and the screen (dashed until
# the robot saw it), and the goals in the order they were handed over.

# %%
fig, ax = plt.subplots(figsize=(7.5, 7.0))
ax.add_patch(Circle(table.center, table.radius, fc="0.6", ec="0.3"))
ax.add_patch(PolygonPatch(screen.vertices, fc="0.75", ec="0.3", ls="--"))
for a, b, _ in LINES:
    ax.plot(*np.array([a, b]).T, color="tab:blue", lw=6, alpha=0.15)
for rect in human_rect_vertices(walkers(60.0)):
    ax.add_patch(PolygonPatch(rect, fc="tab:blue", ec="navy", alpha=0.7))
seg = np.stack([xy[:-1], xy[1:]], axis=1)
lc = LineCollection(seg, array=np.array(log["t"][:-1]), cmap="plasma", linewidths=2.5)
ax.add_collection(lc)
fig.colorbar(lc, ax=ax, shrink=0.8, label="robot time (s)")
for i, g in enumerate(goals):
    ax.plot(*g, "*", color="tab:green", mec="k", ms=16)
    ax.annotate(f"goal {i}", g, textcoords="offset points", xytext=(6, 6))
k_plan, plan = list(log["plans"].items())[-1]
ax.plot(
    plan[:, 0], plan[:, 1], "--", color="tab:red", lw=1.5, label=f"plan at t = {0.1 * k_plan:.1f} s"
)
ax.set(xlim=(0, 10), ylim=(0, 10), aspect="equal", xlabel="x (m)", ylabel="y (m)")
ax.legend(loc="lower right")
ax.set_title(f"a minute among walkers: {len(arrivals)} goals reached")
plt.show()

# %% [markdown]
# ## 4. A plan in space-time
#
# A plan is a trajectory: each row says where the robot will be when, on the caller's clock
# (method §8's time convention: absolute time, increasing towards the goal). Its slope in the
# `(distance, t)` plane is never steeper than 2 m/s, and it may wait.

# %%
fig, ax = plt.subplots(figsize=(7.5, 3.5))
for k, plan in log["plans"].items():
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(plan[:, :2], axis=0), axis=1))])
    ax.plot(plan[:, 2], along, "o-", label=f"plan made at t = {0.1 * k:.1f} s")
ax.set(xlabel="time on the caller's clock (s)", ylabel="distance along the plan (m)")
ax.legend()
plt.show()

# %% [markdown]
# ## 5. Bounded: the graph, the tick time
#
# Every tick retires the nodes in the robot's past and refills the graph towards its 800
# nodes; a tick's time does not creep up with the run's length.

# %%
fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
axes[0].plot(log["t"], log["nodes"])
axes[0].set(ylabel="live nodes", ylim=(0, 1.3 * max(log["nodes"])))
for a in arrivals:
    axes[0].axvline(a, color="tab:green", alpha=0.3)
axes[1].plot(log["t"], log["ms"], ".", ms=2)
axes[1].set(xlabel="robot time (s)", ylabel="tick (ms)", yscale="log")
axes[0].set_title("live nodes (green: a goal reached, a new one handed over) and tick time")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 6. Bad input
#
# Whatever comes from the perception is checked before anything changes: an error names the
# argument and its value, and the next valid call works.

# %%
t = round(log["t"][-1] + dt, 9)
for bad in (
    dict(humans_xytheta=np.array([[1.0, np.nan, 0.0]])),
    dict(humans_xytheta=np.array([[1.0, 2.0, 1 + 1j]])),
    dict(humans_xytheta=np.zeros((2, 2))),
    dict(t=t - 5.0),
):
    args = dict(t=t, robot_xy=robot, humans_xytheta=walkers(t))
    args.update(bad)
    try:
        nav.step(args["t"], args["robot_xy"], args["humans_xytheta"])
    except ValueError as e:
        print("ValueError:", str(e)[:110])
try:
    nav.set_goal(table.center)
except ValueError as e:
    print("ValueError:", e)
print("and the next valid step:", nav.step(t, robot, walkers(t)))

# %%
print(f"notebook ran in {time.perf_counter() - T_START:.1f} s")
