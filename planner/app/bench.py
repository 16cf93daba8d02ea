"""Planner benchmarks (method §13): ``python -m planner.app.bench [--json FILE] [--quick]``.

- ``rrtx_vs_ompl_time_ratio``: on the static 2-D Hotel scene, the wall time OMPL's RRT* (Python
  bindings, Python validity callback) needs to reach a path within 0.2% of the optimum, over
  the time RRTX needs (median over seeds; target >= 2). The optimum is the shortest path of a
  fine visibility graph over the inflated obstacles' boundaries (circumscribed polygons, so
  every graph edge is collision-free and the reference is an upper bound within 1e-5).
- ``tick_median_ms``, ``tick_p95_ms``: one replanning tick (``set_humans`` + lazy ``reduce``)
  on a space-time graph of at least 3,000 nodes with pedestrians walking, every 0.1 s
  (targets 30 and 100 ms), with the SM danger cost of ``hrdanger``.
- ``nodes_per_s``: nodes added per second while growing that graph.
"""

from __future__ import annotations

import argparse
import heapq
import json
import sys
import time

import jax
import numpy as np

import hrdanger as hd
from planner.constants import HORIZON, ROBOT_RADIUS, TICK
from planner.costs import DangerCost
from planner.obstacles import Disc, points_in_collision, segments_in_collision
from planner.rrtx import RRTX
from planner.sim.scenes import HOTEL_BOUNDS, hotel_obstacles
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


def rrtx_time_to(target: float, seed: int, time_limit: float, chunk: int = 25) -> tuple[float, int]:
    """Wall time (and node count) for RRTX to reach ``lmc(start) <= target``."""
    t0 = time.perf_counter()
    p = RRTX(
        Euclidean2D(HOTEL_BOUNDS),
        HOTEL_START,
        HOTEL_GOAL,
        hotel_obstacles(),
        epsilon=0.0,
        seed=seed,
        robot_radius=ROBOT_RADIUS,
    )
    while time.perf_counter() - t0 < time_limit:
        p.grow(chunk)
        if p.path_cost() <= target:
            return time.perf_counter() - t0, p.n
    return float("inf"), p.n


def ompl_time_to(target: float, seed: int, time_limit: float) -> tuple[float, float]:
    """Wall time for OMPL's RRT* (Python validity callback) to reach a path of cost <= target,
    using the objective's cost threshold as the stopping rule; also its best cost."""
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
    obstacles = hotel_obstacles()
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    for k, (lo, hi) in enumerate(HOTEL_BOUNDS):
        bounds.setLow(k, lo)
        bounds.setHigh(k, hi)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)

    def valid(state) -> bool:
        return not points_in_collision(np.array([[state[0], state[1]]]), obstacles, ROBOT_RADIUS)[0]

    si.setStateValidityChecker(valid)
    # Motion checks every ~2 cm (of the 16 m extent), so paths cannot cut the 0.4 m poles.
    si.setStateValidityCheckingResolution(0.00125)
    si.setup()
    start, goal = space.allocState(), space.allocState()
    start[0], start[1] = HOTEL_START
    goal[0], goal[1] = HOTEL_GOAL
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal, 1e-9)
    obj = ob.PathLengthOptimizationObjective(si)
    obj.setCostThreshold(ob.Cost(target))
    pdef.setOptimizationObjective(obj)
    planner = og.RRTstar(si)
    planner.setProblemDefinition(pdef)
    planner.setup()
    t0 = time.perf_counter()
    planner.solve(float(time_limit))
    dt = time.perf_counter() - t0
    best = float(pdef.getSolutionPath().length()) if pdef.hasExactSolution() else float("inf")
    return (dt if best <= target else float("inf")), best


def _walkers(n: int, rng: np.random.Generator):
    """Pedestrians walking up and down the sidewalk at 1.0-1.4 m/s, bouncing at its ends."""
    (x0, x1), (y0, y1) = HOTEL_BOUNDS
    pos = np.c_[rng.uniform(x0 + 0.5, x1 - 0.5, n), rng.uniform(y0 + 1, y1 - 1, n)]
    speed = rng.uniform(1.0, 1.4, n) * rng.choice([-1.0, 1.0], n)
    return pos, speed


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
    engine = [0.0]
    inner_start = cost.pdi_start

    # Engine time: the time spent inside engine calls (DangerCost.pdi goes through pdi_start
    # too); the tick's call is started, then waited for after the pedestrian test.
    def timed_start(a, b):
        t = time.perf_counter()
        finish = inner_start(a, b)
        engine[0] += time.perf_counter() - t

        def timed_finish():
            t = time.perf_counter()
            out = finish()
            engine[0] += time.perf_counter() - t
            return out

        return timed_finish

    cost.pdi_start = timed_start
    t0 = time.perf_counter()
    while p.n < n_nodes:
        p.grow(100)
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


def run(
    seeds: int = 10,
    time_limit: float = 60.0,
    n_nodes: int = 3000,
    n_ticks: int = 100,
    n_humans: int = 6,
    verbose: bool = True,
    tolerance: float = TOLERANCE,
) -> dict:
    """Run both benchmarks; returns the JSON dict (medians; per-seed lists included).
    ``tolerance``: how close to the optimum the race's paths must come (0.2 %; a smoke run
    loosens it so that both planners finish in its short time limit)."""
    say = print if verbose else (lambda *a, **k: None)
    opt = visibility_optimum(HOTEL_START, HOTEL_GOAL)
    target = opt * (1 + tolerance)
    say(f"static Hotel 2-D: optimum {opt:.5f} m (visibility graph), target {target:.5f} m")
    r_times, o_times, ratios, r_nodes = [], [], [], []
    for s in range(seeds):
        tr, nr = rrtx_time_to(target, s, time_limit)
        to, best = ompl_time_to(target, s, time_limit)
        r_times.append(tr)
        o_times.append(to)
        r_nodes.append(nr)
        ratios.append(to / tr if np.isfinite(tr) else 0.0)
        say(f"  seed {s}: RRTX {tr:.2f} s ({nr} nodes), OMPL RRT* {to:.2f} s (best {best:.5f})")
    out = {
        "optimum_m": opt,
        "rrtx_time_s": float(np.median(r_times)),
        "ompl_rrtstar_time_s": float(np.median(o_times)),
        "rrtx_vs_ompl_time_ratio": float(np.median(ratios)),
        "rrtx_times_s": r_times,
        "ompl_times_s": o_times,
        "time_limit_s": time_limit,
    }
    say(
        f"median time to within 0.2%: RRTX {out['rrtx_time_s']:.2f} s, OMPL RRT* "
        f"{out['ompl_rrtstar_time_s']:.2f} s; median ratio {out['rrtx_vs_ompl_time_ratio']:.2f}"
        " (inf: not reached within the limit)"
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
        f"compilations inside timed ticks); growth "
        f"{tick['nodes_per_s']:.0f} nodes/s"
    )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m planner.app.bench", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--json", help="write the results to this JSON file")
    ap.add_argument("--seeds", type=int, default=10, help="seeds of the static comparison")
    ap.add_argument("--time-limit", type=float, default=60.0, help="per planner and seed [s]")
    ap.add_argument("--nodes", type=int, default=3000, help="space-time graph size")
    ap.add_argument("--ticks", type=int, default=100, help="replanning ticks timed")
    ap.add_argument("--humans", type=int, default=6, help="walking pedestrians")
    ap.add_argument("--quick", action="store_true", help="tiny sizes (a smoke test)")
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.time_limit, args.nodes, args.ticks = 1, 5.0, 300, 5
    for name in ("seeds", "nodes", "ticks", "humans"):
        if getattr(args, name) < 1:
            print(f"error: --{name} must be >= 1, got {getattr(args, name)}", file=sys.stderr)
            return 2
    out = run(args.seeds, args.time_limit, args.nodes, args.ticks, args.humans)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2, allow_nan=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
