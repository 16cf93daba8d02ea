"""Fig. 2b and Fig. 3 (:mod:`planner.app.figures`) from the social-navigation benchmark's runs:
``hrnav figures --benchmark DIR``.

The unit drawn is picked by :func:`benchmark_pick`, a rule fixed before looking at the
danger-aware result: among a scene's replay units where ``rrtx-length`` reached the goal, the one
where it came closest to a person. :func:`benchmark_figures` re-runs it with ``rrtx-length`` and
``rrtx-sm`` at the benchmark's own settings and records whether each re-run drove its row's
trajectory.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planner.app import figures
from planner.app.benchmark import load_scene, read_results, row_key, trajectory_sha
from planner.sim import planners, scenarios, simulation

__all__ = ["benchmark_figures", "benchmark_pick", "main"]


def benchmark_pick(rows: list[dict], scene: str, mode: str = "replay"):
    """The benchmark run the figures re-run, by the rule of the module docstring on the
    benchmark's rows: among ``scene``'s ``mode`` units where ``rrtx-length`` reached the goal,
    the one where it came closest to a person (least ``min_distance``; ties to the lowest seed
    and pair); ``None`` without a candidate."""
    cands = [
        r
        for r in rows
        if r["scene"] == scene
        and r["pedestrians"] == mode
        and r["planner"] == "rrtx-length"
        and r.get("success")
        and r.get("min_distance") is not None
    ]
    if not cands:
        return None
    return min(cands, key=lambda r: (float(r["min_distance"]), int(r["seed"]), int(r["pair"])))


def benchmark_figures(scene, rows: list[dict], fig_dir: Path) -> dict:
    """Re-runs the picked benchmark unit of ``scene`` (:func:`benchmark_pick`) with
    ``rrtx-length`` and ``rrtx-sm`` at the benchmark's own settings (graph size, time limit,
    latency, sampling, retiming, planner seed) and draws Fig. 2b and Fig. 3 into ``fig_dir``.
    Returns what was drawn: the unit and, per planner, whether the re-run drove the benchmark
    row's trajectory (equal ``trajectory_sha``; with a measured latency the timing of a re-run
    may differ)."""
    r = benchmark_pick(rows, scene.name)
    if r is None:
        return {}
    pair, seed = int(r["pair"]), int(r["seed"])
    sc = scenarios.draw_scenarios(
        scene, pair + 1, seeds=(seed,), time_limit=float(r["time_limit"])
    )[-1]
    latency = r["latency"]
    latency = "measured" if str(latency) == "measured" else float(latency)
    common = dict(
        start=sc.start,
        goal=sc.goal,
        t0=sc.t0,
        seed=sc.planner_seed,
        n_init=int(r["nodes"]),
        time_limit=float(r["time_limit"]),
        latency=latency,
        sampling=r.get("sampling") or "spacetime",
        retime=r.get("retime") in (True, "True"),
        pedestrians=r["pedestrians"],
    )
    length = planners.simulate(scene, simulation.RunConfig(planner="rrtx-length", **common))
    shots = figures.SnapshotObserver()
    danger = planners.simulate(
        scene, simulation.RunConfig(planner="rrtx-sm", **common), observer=shots
    )
    by_key = {row_key(x): x for x in rows}
    same = {}
    for name, res in (("rrtx-length", length), ("rrtx-sm", danger)):
        row = by_key.get((r["scene"], r["pedestrians"], name, pair, seed))
        same[name] = bool(row) and row.get("trajectory_sha") == trajectory_sha(res.t, res.xy)
    figures.fig2b(length, danger, Path(fig_dir) / "fig2b.png")
    figures.fig3(scene, shots.shots, danger.config, Path(fig_dir) / "fig3.png")
    return {"scene": r["scene"], "pedestrians": r["pedestrians"], "pair": pair, "seed": seed,
            "t0": sc.t0, "same_trajectory_as_benchmark": same}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """``hrnav figures --benchmark DIR [--out docs/figures]``: Fig. 2b and
    Fig. 3 from a benchmark folder's runs (:func:`benchmark_figures`); what was drawn goes to
    ``DIR/figures.json``."""
    ap = argparse.ArgumentParser(prog="hrnav figures", description=main.__doc__)
    ap.add_argument("--benchmark", required=True, help="a benchmark folder (its results.csv)")
    ap.add_argument("--out", default="docs/figures", help="where fig2b.png and fig3.png go")
    ap.add_argument("--data-dir", default=None, help="data folder (default: $HRDANGER_DATA)")
    args = ap.parse_args(argv)
    folder = Path(args.benchmark)
    rows = read_results(folder / "results.csv")
    scene = load_scene("biwi-hotel", args.data_dir)
    drawn = benchmark_figures(scene, rows, Path(args.out))
    if not drawn:
        print("error: no Hotel replay unit where rrtx-length reached the goal", file=sys.stderr)
        return 2
    (folder / "figures.json").write_text(json.dumps(drawn, indent=1) + "\n")
    print(json.dumps(drawn))
    return 0


if __name__ == "__main__":
    sys.exit(main())
