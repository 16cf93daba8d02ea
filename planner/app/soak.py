"""The soak run of ``hrnav bench``: ten minutes of patrol on BIWI Hotel, in bounded memory and time.

The robot patrols between the two ends of the Hotel sidewalk, ``(0, -9)`` and ``(0, 3.5)``,
with the danger-aware SM cost among the replayed people (every pedestrian within the 4 m
sensor), for 600 s of simulated time from ``t0`` = 100 s. It runs as ``hrnav simulate`` in a
fresh process (its resident memory is the run's own), and its ``metrics.json`` is checked:

- no crash (exit status 0), goals reached over and over;
- ``graph_nodes_max`` within 1.5x of the graph size during the first minute
  (``graph_nodes_per_minute[0]``): the receding horizon keeps the graph bounded;
- memory flat after the first minute: the largest resident memory of any later minute at most
  10 % above the first minute's (``rss_mb_per_minute``);
- the last minute's tick p95 within 1.5x of the first minute's (``tick_ms_p95_per_minute``).

Beside that last criterion, which compares two minutes of different crowds (the replay's
people come and go), the report gives the same ratio with the load held equal: each minute's
typical tick had it sensed as many people as the run most often did
(``tick_ms_per_minute_at_equal_load``, :func:`planner.sim.metrics.per_minute_at_equal_load`).
It is what a planner that slows down over a long run would show, whatever the crowd.

:func:`run_soak` returns the curve (tick p95, nodes and memory per minute) and the checks;
:func:`plot_soak` draws it (``docs/figures/soak.png``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = [
    "PATROL_ARGS",
    "SOAK_ARGS",
    "format_curve",
    "markdown",
    "plot_soak",
    "run_soak",
    "soak_checks",
    "write_json",
]

#: The Hotel patrol between the ends of the sidewalk (the scene, the goals, the start time),
#: which the soak and the patrols of every navigator (:mod:`planner.app.patrols`) run.
PATROL_ARGS = (
    "--scene",
    "biwi-hotel",
    "--start",
    "0,-9",
    "--goal",
    "0,3.5",
    "--patrol",
    "--t0",
    "100",
)
#: The soak's ``hrnav simulate`` options: the patrol with the danger-aware SM cost.
SOAK_ARGS = PATROL_ARGS + ("--cost", "danger")


def soak_checks(metrics: dict) -> dict:
    """The soak's criteria (module docstring) from a run's ``metrics.json``: each ratio and
    whether it holds."""
    nodes = [v for v in metrics["graph_nodes_per_minute"] if v is not None]
    rss = [v for v in metrics["rss_mb_per_minute"] if v is not None]
    p95 = [v for v in metrics["tick_ms_p95_per_minute"] if v is not None]
    out = {
        "goals_reached": metrics["goals_reached"],
        "nodes_max_over_first_minute": metrics["graph_nodes_max"] / nodes[0],
        "rss_growth_after_first_minute": (max(rss[1:]) - rss[0]) / rss[0] if len(rss) > 1 else 0.0,
        "tick_p95_last_over_first_minute": p95[-1] / p95[0],
    }
    cpu = [v for v in metrics.get("tick_cpu_ms_p95_per_minute") or [] if v is not None]
    if cpu:  # beside the wall time: on a shared machine, this process's own CPU time
        out["tick_cpu_p95_last_over_first_minute"] = cpu[-1] / cpu[0]
    for clock in ("", "_cpu"):  # the same ratio with the people sensed held equal
        level = metrics.get(f"tick{clock}_ms_per_minute_at_equal_load") or []
        level = [v for v in level if v is not None]
        if level:
            out[f"tick{clock}_last_over_first_minute_at_equal_load"] = level[-1] / level[0]
    out["ok"] = bool(
        out["goals_reached"] >= 2
        and out["nodes_max_over_first_minute"] <= 1.5
        and out["rss_growth_after_first_minute"] < 0.10
        and out["tick_p95_last_over_first_minute"] <= 1.5
    )
    return out


def run_soak(
    duration: float = 600.0,
    data_dir: str | None = None,
    out_dir: str | Path | None = None,
    extra: tuple[str, ...] = (),
) -> dict:
    """Run the soak (``hrnav simulate`` with :data:`SOAK_ARGS` for ``duration`` seconds) in a
    fresh process, writing its files to ``out_dir`` (default: a temporary folder); returns
    ``{"metrics": ..., "checks": ..., "wall_s": ..., "cpu_s": ...}`` (the child's CPU time)."""
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="hrnav-soak-"))
    argv = [sys.executable, "-m", "planner.app.cli", "simulate", *SOAK_ARGS]
    argv += ["--time-limit", f"{duration:g}", "--out", str(out), "--quiet", *extra]
    if data_dir is not None:
        argv += ["--data-dir", str(data_dir)]
    before = os.times()
    tic = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - tic
    after = os.times()
    if proc.returncode != 0:
        raise RuntimeError(f"soak: hrnav simulate failed ({proc.returncode}): {proc.stderr[-500:]}")
    metrics = json.loads((out / "metrics.json").read_text())
    return {
        "metrics": metrics,
        "checks": soak_checks(metrics),
        "wall_s": wall,
        "cpu_s": (after.children_user + after.children_system)
        - (before.children_user + before.children_system),
        "out_dir": str(out),
    }


def write_json(result: dict, path: str | Path, note: str = "") -> Path:
    """Write ``result`` (:func:`run_soak`'s) to ``path`` with ``note`` (the machine, its load,
    the commit: what :func:`markdown` prints under the command). ``docs/results/soak.json`` is
    this file; ``hrnav results`` renders ``docs/results/soak.md`` from it."""
    doc = {k: v for k, v in result.items() if k != "out_dir"}  # a temporary folder, gone
    doc["note"] = note or result.get("note", "")
    return write_json_atomic(path, doc)


def write_json_atomic(path: str | Path, doc: dict) -> Path:
    """Write ``doc`` as indented JSON to ``path`` (its folder made if missing) through a
    temporary file and a rename, so a reader, or a run killed mid-write, never leaves half a
    file; NaN and infinity are written as JSON's extensions ``NaN`` / ``Infinity``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, allow_nan=True) + "\n")
    tmp.replace(path)
    return path


def format_curve(metrics: dict) -> str:
    """The per-minute curve as a table: minute, tick p95 (ms; wall and process CPU), live
    nodes, memory (MB) and, where the run recorded them, the people sensed per tick."""
    n = len(metrics["tick_ms_p95_per_minute"])
    cpu = metrics.get("tick_cpu_ms_p95_per_minute") or [None] * n
    people = metrics.get("humans_sensed_per_minute")
    level = metrics.get("tick_ms_per_minute_at_equal_load")
    head = "minute  tick_p95_ms  cpu_p95_ms  nodes_max  rss_mb" + ("  people" if people else "")
    rows = [head + ("  equal_load_ms" if level else "")]
    series = zip(
        metrics["tick_ms_p95_per_minute"],
        cpu,
        metrics["graph_nodes_per_minute"],
        metrics["rss_mb_per_minute"],
        people or [None] * n,
        level or [None] * n,
    )

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    for m, (p, c, nodes, r, h, e) in enumerate(series, start=1):
        cells = (f(p, ".1f"), f(c, ".1f"), f(nodes, "d"), f(r, ".0f"), f(h, ".1f"), f(e, ".2f"))
        row = f"{m:>6}  {cells[0]:>11}  {cells[1]:>10}  {cells[2]:>9}  {cells[3]:>6}"
        row += f"  {cells[4]:>6}" if people else ""
        rows.append(row + (f"  {cells[5]:>13}" if level else ""))
    return "\n".join(rows)


def _count(n: int, noun: str) -> str:
    """``"1 contact"``, ``"0 contacts"``, ``"3 contacts"``."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def markdown(result: dict, note: str = "") -> str:
    """The soak's report (``docs/results/soak.md``): the command, the per-minute curve, the
    criteria and whether each holds, the run's wall and CPU time; ``note`` says on what
    machine, under what load."""
    m, c = result["metrics"], result["checks"]
    minutes = len(m["tick_ms_p95_per_minute"])
    lines = [
        f"# Soak: {m['time_limit']:g} s of patrol on BIWI Hotel ({minutes} simulated minutes)",
        "",
        "Rendered by `hrnav results` from `docs/results/soak.json`, which `hrnav bench "
        "--soak-json FILE` or `python -m planner.app.soak --json FILE` (`planner/app/soak.py`) "
        f"writes: `hrnav simulate {' '.join(SOAK_ARGS)} --time-limit {m['time_limit']:g}` in a "
        "fresh process, every pedestrian within the 4 m sensor, the danger-aware SM cost.",
        "",
    ]
    if note:
        lines += [note, ""]
    lines += ["```", format_curve(m), "```", ""]
    ok = {True: "holds", False: "fails"}
    lines += [
        "| criterion | measured | target | |",
        "| --- | --- | --- | --- |",
        f"| goals reached | {c['goals_reached']} | over and over (>= 2) "
        f"| {ok[c['goals_reached'] >= 2]} |",
        f"| `graph_nodes_max` / nodes in the first minute | "
        f"{c['nodes_max_over_first_minute']:.3f} | <= 1.5 "
        f"| {ok[c['nodes_max_over_first_minute'] <= 1.5]} |",
        f"| memory growth after the first minute | "
        f"{100 * c['rss_growth_after_first_minute']:+.1f} % | < 10 % "
        f"| {ok[c['rss_growth_after_first_minute'] < 0.10]} |",
        f"| tick p95, last minute / first minute (wall) | "
        f"{c['tick_p95_last_over_first_minute']:.2f} | <= 1.5 "
        f"| {ok[c['tick_p95_last_over_first_minute'] <= 1.5]} |",
    ]
    if "tick_cpu_p95_last_over_first_minute" in c:
        lines.append(
            "| tick p95, last minute / first minute (process CPU time) | "
            f"{c['tick_cpu_p95_last_over_first_minute']:.2f} | (beside the wall time) | |"
        )
    for clock, name in (("", "wall"), ("_cpu", "process CPU time")):
        key = f"tick{clock}_last_over_first_minute_at_equal_load"
        if key in c:
            lines.append(
                f"| typical tick at equal load, last minute / first minute ({name}) | "
                f"{c[key]:.2f} | (beside the p95: the people sensed held equal) | |"
            )
    lines += [
        "",
        f"Ticks: median {m['tick_ms_median']:.1f} ms, p95 {m['tick_ms_p95']:.1f} ms, max "
        f"{m['tick_ms_max']:.0f} ms (wall); {_count(m['ticks_late'], 'planning call')} longer "
        f"than a tick; {_count(m['tick_compiles'], 'compilation')} inside ticks; peak resident "
        f"memory {m['rss_mb_max']:.0f} MB; outcome `{m['outcome']}`, "
        f"{_count(m['collisions'], 'contact')} counted. The run took {result['wall_s']:.0f} s "
        f"of wall time, {result['cpu_s']:.0f} s of CPU time. Curve: `docs/figures/soak.png`.",
        "",
    ]
    return "\n".join(lines)


def plot_soak(result: dict, path: str | Path, title: str = "") -> Path:
    """The soak's curve per simulated minute: tick p95, live nodes and resident memory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = result["metrics"]
    minutes = list(range(1, len(m["tick_ms_p95_per_minute"]) + 1))
    level = m.get("tick_ms_per_minute_at_equal_load")
    once = "1.5x the first minute"
    panels = [  # (key, axis label, legend, colour, the criterion's line and its label, or None)
        ("tick_ms_p95_per_minute", "tick p95 (ms)", "tick p95 (wall)", "tab:red", (1.5, once)),
        ("graph_nodes_per_minute", "live nodes (max)", "live nodes (max)", "tab:blue", (1.5, once)),
        (
            "rss_mb_per_minute",
            "resident memory (MB)",
            "resident memory (MB)",
            "tab:green",
            (1.1, "+10 %"),
        ),
    ]
    if level:  # beside the p95: the typical tick with the people sensed held equal
        legend = "at equal load (wall; no target)"
        panels.insert(
            1, ("tick_ms_per_minute_at_equal_load", "typical tick (ms)", legend, "tab:purple", None)
        )
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.5, 2.3 * len(panels) + 0.4), sharex=True)
    for ax, (key, label, legend, color, line) in zip(axes, panels):
        values = [float("nan") if v is None else v for v in m[key]]
        ax.plot(minutes, values, "o-", color=color, label=legend)
        top = max(v for v in values if v == v)
        if line is not None:
            limit = line[0] * next(v for v in m[key] if v is not None)
            ax.axhline(limit, color="0.5", ls=":", label=line[1])
            top = max(top, limit)
        ax.set_ylabel(label)
        ax.set_ylim(0, 1.45 * top)
        ax.grid(alpha=0.3)
    if m.get("tick_cpu_ms_p95_per_minute"):
        cpu = [float("nan") if v is None else v for v in m["tick_cpu_ms_p95_per_minute"]]
        axes[0].plot(minutes, cpu, "s--", color="tab:orange", label="p95 of CPU time")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("simulated minute")
    c = result["checks"]
    equal = c.get("tick_last_over_first_minute_at_equal_load")
    fig.suptitle(
        title
        or f"Hotel patrol, {len(minutes)} min: {c['goals_reached']} goals reached, nodes "
        f"{c['nodes_max_over_first_minute']:.2f}x, memory "
        f"{100 * c['rss_growth_after_first_minute']:+.1f} %\ntick p95 "
        f"{c['tick_p95_last_over_first_minute']:.2f}x the first minute"
        + ("" if equal is None else f", {equal:.2f}x at equal load"),
        fontsize=10,
    )
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """``python -m planner.app.soak [--duration S] [--json FILE] [--plot FILE] [--markdown FILE]
    [--note TEXT]``."""
    ap = argparse.ArgumentParser(
        prog="python -m planner.app.soak", description=__doc__.split("\n")[0]
    )
    ap.add_argument("--duration", type=float, default=600.0, help="simulated seconds (600)")
    ap.add_argument("--data-dir", default=None, help="BIWI folder (default: $HRDANGER_DATA)")
    ap.add_argument("--out", default=None, help="the run's folder (default: a temporary one)")
    ap.add_argument("--json", default=None, help="write the metrics and checks here")
    ap.add_argument("--plot", default=None, help="draw the curve here (PNG)")
    ap.add_argument("--markdown", default=None, help="write the report here (Markdown)")
    ap.add_argument(
        "--note",
        default=None,
        help="the machine and its load, for the report and --json (default: --from-json's)",
    )
    ap.add_argument(
        "--from-json", default=None, help="report on an earlier run's --json instead of running"
    )
    args = ap.parse_args(argv)
    if not args.duration > 0:
        print(f"error: --duration must be > 0, got {args.duration}", file=sys.stderr)
        return 2
    if args.from_json:
        result = json.loads(Path(args.from_json).read_text())
        result["checks"] = soak_checks(result["metrics"])
    else:
        result = run_soak(args.duration, data_dir=args.data_dir, out_dir=args.out)
    print(format_curve(result["metrics"]))
    print(json.dumps(result["checks"], indent=2))
    note = args.note if args.note is not None else result.get("note", "")
    if args.json:
        write_json(result, args.json, note)
    if args.plot:
        plot_soak(result, args.plot)
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(markdown(result, note))
    return 0 if result["checks"]["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
