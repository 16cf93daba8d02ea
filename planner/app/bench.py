"""Planner benchmarks (method §13): ``python -m planner.app.bench [--json FILE] [--quick]``.

Every speed figure is a ratio against a baseline timed in the same run, or a per-tick time.

- The static race (:func:`race`) on three maps (:func:`race_problems`: the Hotel scene, one
  disc, a narrow gap): each planner's wall time to a path within 0.2 % of the optimum, median
  over seeds. RRTX runs with informed sampling (the map is static and the cost the length).
  The optimum is the shortest path of a fine visibility graph over the inflated obstacles'
  boundaries (circumscribed polygons, so every graph edge is collision-free and the
  reference is an upper bound within 1e-5). The baselines are OMPL's RRT* and Informed RRT*
  through its Python bindings, set up as its users do: a plain Python validity function of
  ``(x, y)``, motions checked every 0.2 % of the extent. ``rrtx_vs_ompl_time_ratio`` (the
  smallest over the maps; target >= 1) is RRT*'s time over RRTX's.
- Growth (:func:`growth_rates`): ``nodes_per_s_2d`` (static Hotel, length cost, to 20,000
  nodes) and ``nodes_per_s_spacetime_danger`` (space-time, SM danger, six walkers present, to
  5,000 nodes).
- ``tick_median_ms``, ``tick_p95_ms`` (:func:`tick_benchmark`): one replanning tick
  (``set_humans`` + lazy ``reduce``) on a space-time graph of at least 3,000 nodes with six
  pedestrians walking on the Hotel sidewalk, every 0.1 s (targets 30 and 100 ms), with the SM
  danger cost of ``hrdanger``; ``nodes_per_s``: nodes added per second growing that graph.
- ``plaza_tick_*_<H>`` (:func:`crowd_tick_benchmark`): the same tick among ``H`` = 20 and 40
  people crossing an 18 m x 18 m plaza, every one in view.
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import sys
import time

import jax
import numpy as np

import hrdanger as hd
from planner.constants import HORIZON, ROBOT_RADIUS, TICK, V_MAX
from planner.costs import DangerCost, Pending
from planner.obstacles import Disc, Polygon, points_in_collision, segments_in_collision
from planner.rrtx import RRTX
from planner.sim import simulation
from planner.sim.scenes import HOTEL_BOUNDS, biwi_hotel, hotel_obstacles, recorded_scene
from planner.spaces import Euclidean2D, SpaceTime

__all__ = ["run", "main", "visibility_optimum", "HOTEL_START", "HOTEL_GOAL"]

HOTEL_START = (0.5, -10.0)  # across the whole sidewalk, past the bench and a pole
HOTEL_GOAL = (-2.0, 4.0)
TOLERANCE = 0.002  # a path within 0.2% of the optimum
_OMPL_SEEDED = False


def visibility_optimum(start, goal, obstacles=None, robot_radius=ROBOT_RADIUS, n_arc=192):
    """Shortest collision-free path length from ``start`` to ``goal`` among discs and polygons
    inflated by ``robot_radius``: Dijkstra over the visibility graph of start, goal and the
    vertices of polygons (``n_arc`` sides) circumscribing each inflated disc and each rounded
    corner of an inflated polygon (default obstacles: the Hotel scene)."""
    obstacles = hotel_obstacles() if obstacles is None else obstacles
    circles = []
    for ob in obstacles:
        if isinstance(ob, Disc):
            circles.append((ob.center, ob.radius + robot_radius))
        else:
            circles += [(v, robot_radius) for v in ob.vertices]
    pts = [np.asarray(start, float), np.asarray(goal, float)]
    ang = np.linspace(0.0, 2 * np.pi, n_arc, endpoint=False)
    for c, rad in circles:
        rr = rad * (1 + 1e-6) / np.cos(np.pi / n_arc)
        pts += list(c + rr * np.c_[np.cos(ang), np.sin(ang)])
    P = np.array(pts)
    keep = ~points_in_collision(P, obstacles, robot_radius)
    keep[:2] = True
    P = P[keep]
    n = len(P)
    i, j = np.triu_indices(n, 1)
    free = ~segments_in_collision(P[i], P[j], obstacles, robot_radius)
    w = np.linalg.norm(P[i] - P[j], axis=1)
    adj: list[list] = [[] for _ in range(n)]
    for a, b, c in zip(i[free].tolist(), j[free].tolist(), w[free].tolist()):
        adj[a].append((b, c))
        adj[b].append((a, c))
    dist = np.full(n, np.inf)
    dist[0] = 0.0
    pq = [(0.0, 0)]
    while pq:
        d, u = heapq.heappop(pq)
        if d > dist[u]:
            continue
        for v, c in adj[u]:
            if d + c < dist[v]:
                dist[v] = d + c
                heapq.heappush(pq, (d + c, v))
    return float(dist[1])


RaceProblem = tuple  # (bounds ((x0, x1), (y0, y1)), obstacles, start (2,), goal (2,))


def race_problems() -> dict[str, RaceProblem]:
    """The static 2-D race maps: the Hotel scene (start to goal across the whole sidewalk,
    past the bench and a pole), one disc between start and goal on a 10 m square, and a
    10 m square split by a 0.4 m thick wall with a 0.8 m gap (0.4 m of free width for the
    robot's centre) on the straight line from start to goal (the narrow passage the optimal
    path, 7 m straight, runs through)."""
    wall_lo = Polygon([(4.8, 0.0), (5.2, 0.0), (5.2, 4.6), (4.8, 4.6)])
    wall_hi = Polygon([(4.8, 5.4), (5.2, 5.4), (5.2, 10.0), (4.8, 10.0)])
    square = ((0.0, 10.0), (0.0, 10.0))
    return {
        "hotel": (HOTEL_BOUNDS, hotel_obstacles(), HOTEL_START, HOTEL_GOAL),
        "disc": (square, [Disc((5.0, 5.0), 0.5)], (1.0, 5.0), (9.0, 5.4)),
        "gap": (square, [wall_lo, wall_hi], (1.5, 5.0), (8.5, 5.0)),
    }


def python_validity(obstacles, robot_radius: float = ROBOT_RADIUS):
    """The state validity checker an OMPL user writes: a plain Python function of the state's
    ``(x, y)`` (no NumPy per call) that is ``False`` within ``robot_radius`` of a disc or a
    polygon (inside it, or within ``robot_radius`` of an edge); the same sets as
    :func:`planner.obstacles.points_in_collision`."""
    rr2 = float(robot_radius) ** 2
    discs = []
    polys = []
    for ob in obstacles:
        if isinstance(ob, Disc):
            cx, cy = (float(c) for c in ob.center)
            discs.append((cx, cy, (float(ob.radius) + float(robot_radius)) ** 2))
        else:
            vs = [(float(x), float(y)) for x, y in ob.vertices]
            polys.append(list(zip(vs, vs[1:] + vs[:1])))

    def valid(state) -> bool:
        x, y = state[0], state[1]
        for cx, cy, r2 in discs:
            if (x - cx) * (x - cx) + (y - cy) * (y - cy) <= r2:
                return False
        for edges in polys:
            inside = False
            for (ax, ay), (bx, by) in edges:
                if (ay > y) != (by > y) and x < ax + (y - ay) * (bx - ax) / (by - ay):
                    inside = not inside
                dx, dy = bx - ax, by - ay
                t = ((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)
                t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                ex, ey = ax + t * dx - x, ay + t * dy - y
                if ex * ex + ey * ey <= rr2:
                    return False
            if inside:
                return False
        return True

    return valid


def rrtx_time_to(
    target: float,
    seed: int,
    time_limit: float,
    problem: RaceProblem | None = None,
    informed: bool = True,
) -> tuple[float, int]:
    """Wall time (and node count) for RRTX (epsilon 0) to reach a path of cost ``<= target``
    on ``problem`` (default: the Hotel race), checked every 25 samples. ``informed``: RRTX's
    informed sampling (on, as a user of RRTX sets it on a static map with the length cost;
    off: the uniform sampling of the paper)."""
    bounds, obstacles, start, goal = problem or race_problems()["hotel"]
    t0 = time.perf_counter()
    p = RRTX(
        Euclidean2D(bounds),
        start,
        goal,
        obstacles,
        epsilon=0.0,
        seed=seed,
        robot_radius=ROBOT_RADIUS,
        informed=informed,
    )
    while time.perf_counter() - t0 < time_limit:
        p.grow(25)
        if p.path_cost() <= target:
            return time.perf_counter() - t0, p.n
    return float("inf"), p.n


def ompl_time_to(
    target: float,
    seed: int,
    time_limit: float,
    problem: RaceProblem | None = None,
    planner: str = "RRTstar",
) -> tuple[float, float]:
    """Wall time for OMPL's ``planner`` (``RRTstar`` or ``InformedRRTstar``) to reach a path
    of cost ``<= target`` on ``problem`` (default: the Hotel race), set up as its
    tutorials do: a plain Python validity function of ``(x, y)`` (:func:`python_validity`),
    motions checked every 0.2 % of the space's extent, the path length objective with the
    target as its cost threshold (the stopping rule). Also returns its best cost."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    global _OMPL_SEEDED
    if not _OMPL_SEEDED:
        # OMPL takes a seed only before its first random number; later runs in the same
        # process continue that stream (so seeds differ per run, but not reproducibly).
        ou.RNG.setSeed(seed + 1)
        _OMPL_SEEDED = True
    ou.setLogLevel(ou.LOG_WARN if hasattr(ou, "LOG_WARN") else ou.LogLevel.LOG_WARN)
    bounds_xy, obstacles, start_xy, goal_xy = problem or race_problems()["hotel"]
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    for k, (lo, hi) in enumerate(bounds_xy):
        bounds.setLow(k, lo)
        bounds.setHigh(k, hi)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(python_validity(obstacles))
    # every 0.2 % of the extent (3 cm on the Hotel map): a motion cannot cut a 0.4 m pole
    si.setStateValidityCheckingResolution(0.002)
    si.setup()
    start, goal = space.allocState(), space.allocState()
    start[0], start[1] = start_xy
    goal[0], goal[1] = goal_xy
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal, 1e-9)
    obj = ob.PathLengthOptimizationObjective(si)
    obj.setCostThreshold(ob.Cost(target))
    pdef.setOptimizationObjective(obj)
    if planner not in ("RRTstar", "InformedRRTstar"):
        raise ValueError(f"planner must be RRTstar or InformedRRTstar, got {planner!r}")
    pl = getattr(og, planner)(si)
    pl.setProblemDefinition(pdef)
    pl.setup()
    t0 = time.perf_counter()
    pl.solve(float(time_limit))
    dt = time.perf_counter() - t0
    best = float(pdef.getSolutionPath().length()) if pdef.hasExactSolution() else float("inf")
    return (dt if best <= target else float("inf")), best


def _walkers(n: int, rng: np.random.Generator):
    """Pedestrians walking up and down the sidewalk at 1.0-1.4 m/s, bouncing at its ends."""
    (x0, x1), (y0, y1) = HOTEL_BOUNDS
    pos = np.c_[rng.uniform(x0 + 0.5, x1 - 0.5, n), rng.uniform(y0 + 1, y1 - 1, n)]
    speed = rng.uniform(1.0, 1.4, n) * rng.choice([-1.0, 1.0], n)
    return pos, speed


def time_engine_calls(cost: DangerCost) -> list[float]:
    """Wrap ``cost.pdi_start`` so that the time spent inside engine calls (starting, advancing
    and waiting for them) adds up in the returned one-element list, in seconds."""
    engine = [0.0]
    inner_start = cost.pdi_start

    def timed(fn):
        def run():
            t = time.perf_counter()
            out = fn()
            engine[0] += time.perf_counter() - t
            return out

        return run

    def timed_start(a, b):
        t = time.perf_counter()
        pending = inner_start(a, b)
        engine[0] += time.perf_counter() - t
        step = getattr(pending, "advance", None)
        return Pending(timed(pending), None if step is None else timed(step))

    cost.pdi_start = timed_start
    return engine


def tick_benchmark(
    n_nodes: int,
    n_ticks: int,
    n_humans: int,
    seed: int,
    model=None,
    warmup: int = 20,
    dtype="float32",
    epsilon: float = 0.05,
    gamma: float | None = None,
    rebuild_fraction: float | None = None,
) -> dict:
    """Grow a space-time graph to ``n_nodes`` nodes, then time ``n_ticks`` ticks of 0.1 s:
    pedestrians move, ``set_humans`` re-costs and propagates, lazy ``reduce``, robot moves.
    ``rebuild_fraction`` (default: the planner's) picks how cost changes are propagated."""
    if model is None:
        model = hd.StochasticModel()
    rng = np.random.default_rng(seed)
    space = SpaceTime(HOTEL_BOUNDS, horizon=HORIZON)
    cost = DangerCost(model, dtype=dtype)
    p = RRTX(
        space,
        HOTEL_START,
        HOTEL_GOAL,
        hotel_obstacles(),
        cost=cost,
        epsilon=epsilon,
        seed=seed,
        gamma=gamma,
        **({} if rebuild_fraction is None else {"rebuild_fraction": rebuild_fraction}),
    )
    # Engine time: the time spent inside engine calls (DangerCost.pdi goes through pdi_start
    # too); the tick's call is started, then waited for after the pedestrian test.
    engine = time_engine_calls(cost)
    t0 = time.perf_counter()
    while p.n < n_nodes:
        p.grow(n_nodes - p.n)
    grow_s = time.perf_counter() - t0
    pos, speed = _walkers(n_humans, rng)
    (_, _), (y0, y1) = HOTEL_BOUNDS
    compiles = [0]

    def on_event(name, *args, **kwargs):
        if name == "/jax/core/compile/backend_compile_duration":
            compiles[0] += 1

    jax.monitoring.register_event_duration_secs_listener(on_event)
    times, cpu, eng, recosted, compiled = [], [], [], [], []
    rebuilds0 = 0
    for k in range(n_ticks + warmup):
        compiles[0] = 0
        pos[:, 1] += TICK * speed
        flip = (pos[:, 1] < y0 + 0.5) | (pos[:, 1] > y1 - 0.5)
        speed[flip] *= -1.0
        theta = np.where(speed > 0, np.pi / 2, -np.pi / 2)
        poses = np.c_[pos, theta]
        engine[0] = 0.0
        if k == warmup:
            rebuilds0 = p.n_rebuilds
        # Wall time, and process CPU time beside it: on a shared machine the wall time also
        # counts the other processes' turns (the CPU time counts every thread of this one,
        # XLA's included, so it can exceed the wall time on an idle machine).
        c = time.process_time()
        t = time.perf_counter()
        p.set_humans(poses, time=TICK * k)
        p.reduce(drain=False)
        dt = time.perf_counter() - t
        dc = time.process_time() - c
        if k >= warmup:
            times.append(dt)
            cpu.append(dc)
            eng.append(engine[0])
            recosted.append(p.last_recosted)
            compiled.append(compiles[0])
        p.move_robot(TICK)
    times = np.array(times) * 1e3
    cpu = np.array(cpu) * 1e3
    return {
        "tick_median_ms": float(np.median(times)),
        "tick_p95_ms": float(np.percentile(times, 95)),
        "tick_max_ms": float(times.max()),
        "tick_cpu_median_ms": float(np.median(cpu)),
        "tick_cpu_p95_ms": float(np.percentile(cpu, 95)),
        # ticks whose cost changes were propagated by one Dijkstra (RRTX.rebuild_fraction)
        "tick_rebuilds": int(p.n_rebuilds - rebuilds0),
        "tick_engine_median_ms": float(np.median(eng) * 1e3),
        "tick_recosted_median": float(np.median(recosted)),
        # XLA compilations inside timed ticks (new engine batch buckets; each is seconds here)
        "tick_compiles": int(np.sum(compiled)),
        "tick_median_ms_without_compiles": float(np.median(times[np.array(compiled) == 0]))
        if np.any(np.array(compiled) == 0)
        else float("nan"),
        "tick_nodes": int(p.n),
        "tick_edges": int(p.snapshot()["edges"].shape[0]),
        "nodes_per_s": float(p.n / grow_s),
    }


def growth_rates(
    n_2d: int = 20_000,
    n_st: int = 5_000,
    n_humans: int = 6,
    seed: int = 0,
    model=None,
) -> dict:
    """Nodes added per second by :meth:`RRTX.grow`: ``nodes_per_s_2d`` (the static Hotel
    scene in the plane, length cost, grown to ``n_2d`` nodes) and
    ``nodes_per_s_spacetime_danger`` (space-time, SM danger cost in float32 with its kernels
    compiled first, as the navigator does, ``n_humans`` walkers present, to ``n_st`` nodes)."""
    if model is None:
        model = hd.StochasticModel()
    rng = np.random.default_rng(seed)
    pos, speed = _walkers(n_humans, rng)
    poses = np.c_[pos, np.where(speed > 0, np.pi / 2, -np.pi / 2)]

    def plane():
        return RRTX(
            Euclidean2D(HOTEL_BOUNDS), HOTEL_START, HOTEL_GOAL, hotel_obstacles(), seed=seed
        )

    def spacetime():
        cost = DangerCost(model, dtype="float32")
        cost.warm_up(n_humans)
        p = RRTX(
            SpaceTime(HOTEL_BOUNDS, horizon=HORIZON),
            HOTEL_START,
            HOTEL_GOAL,
            hotel_obstacles(),
            cost=cost,
            epsilon=0.05,
            seed=seed,
        )
        p.set_humans(poses, time=0.0)
        return p

    out = {}
    for name, make, n in (("2d", plane, n_2d), ("spacetime_danger", spacetime, n_st)):
        p = make()
        t = time.perf_counter()
        while p.n < n:
            p.grow(min(500, n - p.n))
        out[f"nodes_per_s_{name}"] = p.n / (time.perf_counter() - t)
    out["growth_nodes_2d"], out["growth_nodes_spacetime"] = n_2d, n_st
    return out


PLAZA_BOUNDS = ((-9.0, 9.0), (-9.0, 9.0))  # an 18 m x 18 m plaza without obstacles
PLAZA_START, PLAZA_GOAL = (-8.0, -8.0), (8.0, 8.0)


def crowd_tick_benchmark(
    n_humans: int,
    n_nodes: int = 3000,
    n_ticks: int = 50,
    seed: int = 0,
    model=None,
    warmup: int = 10,
) -> dict:
    """The replanning tick among ``n_humans`` people crossing an 18 m x 18 m plaza
    (:data:`PLAZA_BOUNDS`), every one in view, on a space-time graph of ``n_nodes`` nodes
    with the SM danger cost (float32, kernels compiled first): per tick the people walk on
    (1.0-1.4 m/s, random headings, reflected at the walls), ``set_humans`` + lazy ``reduce``
    are timed, the robot moves. Returns ``median_ms``, ``p95_ms``, ``cpu_median_ms``,
    ``engine_median_ms`` (blocked in engine calls), ``recosted_median``, ``nodes``,
    ``edges``."""
    if model is None:
        model = hd.StochasticModel()
    rng = np.random.default_rng(seed)
    (x0, x1), (y0, y1) = PLAZA_BOUNDS
    cost = DangerCost(model, dtype="float32")
    cost.warm_up(max(n_humans, 1))
    p = RRTX(
        SpaceTime(PLAZA_BOUNDS, horizon=HORIZON),
        PLAZA_START,
        PLAZA_GOAL,
        cost=cost,
        epsilon=0.05,
        seed=seed,
    )
    while p.n < n_nodes:
        p.grow(n_nodes - p.n)
    pos = np.c_[
        rng.uniform(x0 + 0.5, x1 - 0.5, n_humans), rng.uniform(y0 + 0.5, y1 - 0.5, n_humans)
    ]
    heading = rng.uniform(-np.pi, np.pi, n_humans)
    vel = rng.uniform(1.0, 1.4, n_humans)[:, None] * np.c_[np.cos(heading), np.sin(heading)]
    engine = time_engine_calls(cost)
    wall, cpu, eng, recosted = [], [], [], []
    for k in range(n_ticks + warmup):
        pos += TICK * vel
        for j, (lo, hi) in enumerate(PLAZA_BOUNDS):
            out = (pos[:, j] < lo + 0.3) | (pos[:, j] > hi - 0.3)
            vel[out, j] *= -1.0
        poses = np.c_[pos, np.arctan2(vel[:, 1], vel[:, 0])]
        engine[0] = 0.0
        c = time.process_time()
        t = time.perf_counter()
        p.set_humans(poses, time=TICK * k)
        p.reduce(drain=False)
        dt = time.perf_counter() - t
        dc = time.process_time() - c
        if k >= warmup:
            wall.append(dt)
            cpu.append(dc)
            eng.append(engine[0])
            recosted.append(p.last_recosted)
        p.move_robot(TICK)
    wall = np.array(wall) * 1e3
    return {
        "median_ms": float(np.median(wall)),
        "p95_ms": float(np.percentile(wall, 95)),
        "cpu_median_ms": float(np.median(cpu) * 1e3),
        "engine_median_ms": float(np.median(eng) * 1e3),
        "recosted_median": float(np.median(recosted)),
        "nodes": int(p.n),
        "edges": int(p.snapshot()["edges"].shape[0]),
    }


SCALING_PEOPLE = (5, 10, 20, 40, 60)
SCALING_NODES = (1_000, 3_000, 10_000, 30_000)


def tick_scaling(
    people=SCALING_PEOPLE,
    nodes=SCALING_NODES,
    n_people_fixed: int = 10,
    n_nodes_fixed: int = 3000,
    n_ticks: int = 30,
    path=None,
    say=print,
) -> list[dict]:
    """The plaza tick (:func:`crowd_tick_benchmark`) against the people in view (``people``,
    on ``n_nodes_fixed`` nodes) and against the graph size (``nodes``, with
    ``n_people_fixed`` people). Each row is written to the JSON-lines file ``path`` as it is
    measured (rows already there with the same sizes are kept, so an interrupted run
    resumes); returns the rows (``people``, ``nodes`` and the benchmark's keys)."""
    done: dict[tuple[int, int], dict] = {}
    if path is not None and os.path.exists(path):
        with open(path) as f:
            for line in f:
                row = json.loads(line)
                done[(row["people"], row["target_nodes"])] = row
    rows = []
    plan = [(h, n_nodes_fixed) for h in people] + [
        (n_people_fixed, n) for n in nodes if n != n_nodes_fixed
    ]
    for h, n in plan:
        if (h, n) not in done:
            row = {"people": h, "target_nodes": n, **crowd_tick_benchmark(h, n, n_ticks)}
            if path is not None:
                with open(path, "a") as f:
                    f.write(json.dumps(row) + "\n")
            done[(h, n)] = row
        row = done[(h, n)]
        say(
            f"plaza tick, {h} people, {row['nodes']} nodes ({row['edges']} edges): median "
            f"{row['median_ms']:.1f} ms, p95 {row['p95_ms']:.1f} ms, CPU {row['cpu_median_ms']:.1f}"
            f" ms, engine {row['engine_median_ms']:.1f} ms"
        )
        rows.append(row)
    return rows


def scaling_markdown(rows: list[dict]) -> str:
    """The rows of :func:`tick_scaling` as a Markdown table."""
    out = [
        "| people in view | nodes | edges | re-costed edges | tick median (ms) | p95 (ms) "
        "| CPU median (ms) | blocked in the engine (ms) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        out.append(
            f"| {r['people']} | {r['nodes']:,} | {r['edges']:,} | {r['recosted_median']:,.0f} "
            f"| {r['median_ms']:.1f} | {r['p95_ms']:.1f} | {r['cpu_median_ms']:.1f} "
            f"| {r['engine_median_ms']:.1f} |"
        )
    return "\n".join(out) + "\n"


RACE_PLANNERS = ("rrtx", "ompl_rrtstar", "ompl_informed_rrtstar")


def race(seeds: int = 10, time_limit: float = 60.0, say=print) -> dict:
    """The static race on every map of :func:`race_problems`: each planner's wall time to a
    path within 0.2 % of the visibility-graph optimum, seeds interleaved (RRTX, OMPL's RRT*
    and Informed RRT*, one after the other per seed), medians.

    Keys per map ``M``: ``race_M_optimum_m``, ``race_M_<planner>_time_s`` (medians; inf when
    most seeds missed the limit) and their per-seed lists, and the ratios of OMPL's median
    over RRTX's: ``rrtx_vs_ompl_time_ratio_M`` (against RRT*) and
    ``rrtx_vs_ompl_informed_time_ratio_M`` (against Informed RRT*). The two keys without a map
    are the smallest over the maps."""
    out: dict = {}
    ratios: dict[str, list] = {"rrtx_vs_ompl": [], "rrtx_vs_ompl_informed": []}
    for name, prob in race_problems().items():
        bounds, obstacles, start, goal = prob
        opt = visibility_optimum(start, goal, obstacles)
        target = opt * (1 + TOLERANCE)
        say(f"race {name}: optimum {opt:.5f} m (visibility graph), target {target:.5f} m")
        times: dict[str, list] = {k: [] for k in RACE_PLANNERS}
        for s in range(seeds):
            times["rrtx"].append(rrtx_time_to(target, s, time_limit, prob)[0])
            times["ompl_rrtstar"].append(ompl_time_to(target, s, time_limit, prob)[0])
            times["ompl_informed_rrtstar"].append(
                ompl_time_to(target, s, time_limit, prob, "InformedRRTstar")[0]
            )
            say(f"  seed {s}: " + ", ".join(f"{k} {times[k][-1]:.3f} s" for k in RACE_PLANNERS))
        med = {k: float(np.median(v)) for k, v in times.items()}
        out[f"race_{name}_optimum_m"] = opt
        for k in RACE_PLANNERS:
            out[f"race_{name}_{k}_time_s"] = med[k]
            out[f"race_{name}_{k}_times_s"] = times[k]
        for key, num in (
            ("rrtx_vs_ompl", "ompl_rrtstar"),
            ("rrtx_vs_ompl_informed", "ompl_informed_rrtstar"),
        ):
            r = med[num] / med["rrtx"] if np.isfinite(med["rrtx"]) else 0.0
            out[f"{key}_time_ratio_{name}"] = r
            ratios[key].append(r)
        say("  medians: " + ", ".join(f"{k} {med[k]:.3f} s" for k in RACE_PLANNERS))
    for key, rs in ratios.items():
        out[f"{key}_time_ratio"] = float(min(rs))
    out["race_time_limit_s"] = time_limit
    out["race_seeds"] = seeds
    return out


def run(
    seeds: int = 10,
    time_limit: float = 60.0,
    n_nodes: int = 3000,
    n_ticks: int = 100,
    n_humans: int = 6,
    verbose: bool = True,
    plaza: tuple[int, ...] = (20, 40),
    growth: tuple[int, int] = (20_000, 5_000),
) -> dict:
    """Run the planner benchmarks; returns the JSON dict (medians; per-seed lists included):
    :func:`race`, :func:`growth_rates` (``growth``: the 2-D and the space-time size),
    :func:`tick_benchmark`, and the crowd ticks of :func:`crowd_tick_benchmark` with 20 and 40
    people (``plaza``; keys ``plaza_tick_*_<H>``)."""
    say = print if verbose else (lambda *a, **k: None)
    out = race(seeds, time_limit, say)
    # the Hotel race under its earlier key names
    out["optimum_m"] = out["race_hotel_optimum_m"]
    out["rrtx_time_s"] = out["race_hotel_rrtx_time_s"]
    out["ompl_rrtstar_time_s"] = out["race_hotel_ompl_rrtstar_time_s"]
    out["time_limit_s"] = time_limit
    say(
        f"race: OMPL RRT* / RRTX {out['rrtx_vs_ompl_time_ratio']:.2f}, Informed RRT* / RRTX "
        f"{out['rrtx_vs_ompl_informed_time_ratio']:.2f} (smallest over the maps)"
    )
    g = growth_rates(*growth)
    out.update(g)
    say(
        f"growth: {g['nodes_per_s_2d']:.0f} nodes/s in 2-D to {growth[0]} nodes, "
        f"{g['nodes_per_s_spacetime_danger']:.0f} nodes/s in space-time (SM, 6 walkers) to "
        f"{growth[1]}"
    )
    tick = tick_benchmark(n_nodes, n_ticks, n_humans, seed=0)
    out.update(tick)
    say(
        f"space-time tick ({tick['tick_nodes']} nodes, {tick['tick_edges']} edges, {n_humans} "
        f"pedestrians): median {tick['tick_median_ms']:.1f} ms, p95 {tick['tick_p95_ms']:.1f} ms,"
        f" max {tick['tick_max_ms']:.1f} ms; CPU time median {tick['tick_cpu_median_ms']:.1f} "
        f"ms, p95 {tick['tick_cpu_p95_ms']:.1f} ms ({tick['tick_rebuilds']} tree rebuilds; "
        f"engine {tick['tick_engine_median_ms']:.1f} ms for "
        f"{tick['tick_recosted_median']:.0f} re-costed edges; {tick['tick_compiles']} XLA "
        f"compilations inside timed ticks)"
    )
    for h in plaza:
        c = crowd_tick_benchmark(h, n_nodes, n_ticks=max(10, n_ticks // 2))
        out.update({f"plaza_tick_{k}_{h}": v for k, v in c.items()})
        say(
            f"plaza tick, {h} people in view, {c['nodes']} nodes: median {c['median_ms']:.1f} "
            f"ms, p95 {c['p95_ms']:.1f} ms (engine {c['engine_median_ms']:.1f} ms)"
        )
    return out


CROSSING = {"start": (0.0, -9.0), "goal": (0.0, 3.5), "t0": 5.0}  # a free Hotel crossing


def replay_figures(
    data_dir,
    n_nodes: int = 3000,
    time_limit: float = 6.0,
    crossing_nodes: int | None = None,
    crossing_time_limit: float | None = None,
    crossing_seeds: int = 5,
) -> dict:
    """The whole simulation tick on the UCY university plaza (``ucy-students03``, its default
    run pair, ``time_limit`` s, ``n_nodes`` nodes, SM danger): with the 4 m sensor
    (``univ_replay_tick_ms_*``) and with every pedestrian of the plaza sensed
    (``univ_replay_all_tick_ms_*``), with the people present and sensed per tick on average
    (``univ_replay_pedestrians_mean``, ``univ_replay_sensed_mean``); and the graph's speed
    efficiency on the free Hotel crossing :data:`CROSSING` with the danger and the length cost:
    ``hotel_crossing_time_ratio_<cost>`` = ``time_to_goal`` over the straight-line time at
    ``v_max`` (inf when the goal is not reached), the median over the RRTX seeds
    ``0 .. crossing_seeds - 1`` (``..._max``: the slowest seed; a single seed can be lucky);
    ``crossing_nodes`` and ``crossing_time_limit`` size the crossings (default:
    ``RunConfig``'s, a smoke run's smaller)."""
    out: dict = {}
    univ = recorded_scene("ucy-students03", data_dir)
    cfg = simulation.RunConfig(time_limit=time_limit, n_init=n_nodes)
    res = simulation.simulate(univ, cfg)
    for k in ("tick_ms_median", "tick_ms_p95", "tick_ms_max"):
        out[f"univ_replay_{k}"] = res.metrics[k]
    out["univ_replay_pedestrians_mean"] = float(
        np.all(np.isfinite(res.ped_pose), axis=2).sum(axis=1).mean()
    )
    out["univ_replay_sensed_mean"] = float(res.sensed.sum(axis=1).mean())
    full = simulation.tick_timing(univ, cfg, n_nodes=n_nodes)
    out.update({f"univ_replay_all_{k}": v for k, v in full.items()})
    hotel = biwi_hotel(data_dir)
    straight = float(np.hypot(*np.subtract(CROSSING["goal"], CROSSING["start"]))) / V_MAX
    sizes = {} if crossing_nodes is None else {"n_init": crossing_nodes}
    for cost in ("danger", "length"):
        ratios = []
        for seed in range(max(1, int(crossing_seeds))):
            run = simulation.RunConfig(
                cost=cost, seed=seed, time_limit=crossing_time_limit, **sizes, **CROSSING
            )
            ttg = simulation.simulate(hotel, run).metrics["time_to_goal"]
            ratios.append(float("inf") if ttg is None else ttg / straight)
        out[f"hotel_crossing_time_ratio_{cost}"] = float(np.median(ratios))
        out[f"hotel_crossing_time_ratio_{cost}_max"] = float(np.max(ratios))
    out["hotel_crossing_straight_s"] = straight
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m planner.app.bench", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--json", help="write the results to this JSON file")
    ap.add_argument("--seeds", type=int, default=10, help="seeds of the static comparison")
    ap.add_argument("--time-limit", type=float, default=60.0, help="per planner and seed [s]")
    ap.add_argument("--nodes", type=int, default=3000, help="space-time graph size")
    ap.add_argument(
        "--ticks", type=int, default=None, help="replanning ticks timed (100; --scaling: 30)"
    )
    ap.add_argument("--humans", type=int, default=6, help="walking pedestrians")
    ap.add_argument("--quick", action="store_true", help="tiny sizes (a smoke test)")
    ap.add_argument(
        "--scaling",
        metavar="FILE",
        help="only the plaza tick against people in view and graph size: rows to FILE "
        "(JSON lines, resumed when it exists), the Markdown table to stdout",
    )
    args = ap.parse_args(argv)
    if args.ticks is None:
        args.ticks = 30 if args.scaling else 100
    plaza = (20, 40)
    growth = (20_000, 5_000)
    if args.quick:
        args.seeds, args.time_limit, args.nodes, args.ticks = 1, 5.0, 300, 5
        plaza = (2, 4)
        growth = (2_000, 500)
    for name in ("seeds", "nodes", "ticks", "humans"):
        if getattr(args, name) < 1:
            print(f"error: --{name} must be >= 1, got {getattr(args, name)}", file=sys.stderr)
            return 2
    if args.scaling:
        print(scaling_markdown(tick_scaling(path=args.scaling, n_ticks=args.ticks)))
        return 0
    out = run(
        args.seeds, args.time_limit, args.nodes, args.ticks, args.humans, plaza=plaza, growth=growth
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2, allow_nan=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
