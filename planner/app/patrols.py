"""Patrols on BIWI Hotel with each RRTX navigator: goals and contacts per minute over a long run.

Each run is the soak's patrol without the soak's cost (:data:`planner.app.soak.PATROL_ARGS`:
between ``(0, -9)`` and ``(0, 3.5)`` from ``t0`` = 100 s, every pedestrian within the 4 m
sensor) for ``duration`` simulated seconds, with one navigator of :data:`PATROL_PLANNERS` and
one pedestrian mode, as ``hrnav simulate`` in a fresh process. Each process runs as a benchmark
worker does (:data:`planner.app.benchmark.WORKER_ENV`: one XLA thread), so with ``--latency
measured`` the planning latency is that of one core, as in the benchmark's rows.

One JSON line per finished run goes to ``FILE`` as the run ends (:func:`run_patrols`); a rerun
reads the finished lines and runs only the missing ``(planner, pedestrians)`` runs, so a killed
series resumes where it stopped. :func:`markdown` renders the table from the file alone.

``hrnav patrols --out FILE [--markdown FILE] [--duration S] [--latency L]
[--planners ...] [--pedestrians ...]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from planner.app.bench_runs import current_commit
from planner.app.benchmark import WORKER_ENV
from planner.app.engine_bench import cpu_description
from planner.app.soak import PATROL_ARGS
from planner.sim.pedestrians import PEDESTRIAN_MODES
from planner.sim.simulation import MODELS

__all__ = [
    "PATROL_PLANNERS",
    "PATROL_ARGS",
    "simulate_args",
    "patrol_row",
    "read_rows",
    "run_patrols",
    "markdown",
    "summary",
]

#: The navigators of the patrols: every RRTX variant of the benchmark.
PATROL_PLANNERS = ("rrtx-length", "rrtx-sm", "rrtx-gmr", "rrtx-gmm", "rrtx-cv")
#: What a row keeps of the run's ``metrics.json``.
KEPT = (
    "goals_reached",
    "collisions",
    "collisions_robot_on_person",
    "collisions_person_on_robot",
    "min_distance",
    "time_not_moving",
    "side_switches",
    "tick_ms_median",
    "tick_ms_p95",
    "tick_ms_max",
    "ticks_late",
    "tick_compiles",
    "outcome",
)


def simulate_args(planner: str) -> list[str]:
    """The ``hrnav simulate`` options that select the benchmark navigator ``planner``."""
    if planner == "rrtx-length":
        return ["--planner", "rrtx", "--cost", "length"]
    if planner == "rrtx-cv":
        return ["--planner", "rrtx-cv"]
    model = planner.removeprefix("rrtx-")
    if not planner.startswith("rrtx-") or model not in MODELS:
        raise ValueError(
            f"planner must be rrtx-length, rrtx-cv or rrtx-MODEL with MODEL one of "
            f"{', '.join(MODELS)}; got {planner!r}"
        )
    return ["--planner", "rrtx", "--cost", "danger", "--model", model]


def _latency_text(v) -> str:
    """A latency setting as text: ``measured``, or seconds as ``%g`` (``0.0`` and ``"0"`` alike)."""
    return "measured" if str(v) == "measured" else f"{float(v):g}"


def patrol_row(planner: str, pedestrians: str, metrics: dict, wall_s: float) -> dict:
    """One run's line: what :data:`KEPT` names of its metrics, and the rates per simulated
    minute (``goals_per_minute``, ``contacts_per_minute``: contact onsets, ``collisions``)."""
    minutes = float(metrics["time_limit"]) / 60.0
    row = {"planner": planner, "pedestrians": pedestrians, "duration_s": metrics["time_limit"]}
    row.update({k: metrics.get(k) for k in KEPT})
    row["latency"] = _latency_text(metrics.get("latency", 0.0))
    row["goals_per_minute"] = metrics["goals_reached"] / minutes
    row["contacts_per_minute"] = metrics["collisions"] / minutes
    row["wall_s"] = round(wall_s, 2)
    return row


def read_rows(path: str | Path) -> list[dict]:
    """The finished runs of ``path`` (none when it is missing); a last line cut off by a kill
    is dropped."""
    path = Path(path)
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # a line cut off mid-write
    return rows


def _simulate(
    planner: str,
    pedestrians: str,
    duration: float,
    latency: str,
    data_dir: str | None,
    extra: Sequence[str] = (),
) -> tuple[dict, float]:
    """``hrnav simulate`` of one patrol in a fresh process (``extra``: more of its options):
    its metrics and wall time."""
    out = Path(tempfile.mkdtemp(prefix="hrnav-patrol-"))
    argv = [sys.executable, "-m", "planner.app.cli", "simulate", *PATROL_ARGS]
    argv += simulate_args(planner)
    argv += ["--pedestrians", pedestrians, "--time-limit", f"{duration:g}"]
    argv += ["--latency", str(latency), "--out", str(out), "--quiet", *extra]
    if data_dir is not None:
        argv += ["--data-dir", str(data_dir)]
    env = dict(os.environ, **WORKER_ENV)
    tic = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - tic
    if proc.returncode != 0:
        raise RuntimeError(
            f"patrol {planner} {pedestrians}: hrnav simulate failed ({proc.returncode}): "
            f"{proc.stderr[-500:]}"
        )
    return json.loads((out / "metrics.json").read_text()), wall


def run_patrols(
    path: str | Path,
    planners: Sequence[str] = PATROL_PLANNERS,
    pedestrians: Sequence[str] = PEDESTRIAN_MODES,
    duration: float = 600.0,
    latency: str = "measured",
    data_dir: str | None = None,
    simulate: Callable | None = None,
    log=print,
    extra: Sequence[str] = (),
) -> list[dict]:
    """Run (or resume) every ``(planner, pedestrians)`` patrol into the JSON lines of
    ``path``; returns its rows. ``simulate(planner, pedestrians, duration, latency, data_dir,
    extra)`` runs one (default: ``hrnav simulate`` in a fresh process; ``extra``: more of its
    options). A file holding runs of another duration or latency is refused
    (``ValueError`` naming it) before anything runs."""
    for p in planners:
        simulate_args(p)  # a bad name fails before anything runs
    for mode in pedestrians:
        if mode not in PEDESTRIAN_MODES:
            raise ValueError(f"pedestrians must be of {', '.join(PEDESTRIAN_MODES)}; got {mode!r}")
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration must be a positive number of seconds; got {duration!r}")
    path = Path(path)
    rows = read_rows(path)
    for r in rows:
        if float(r["duration_s"]) != float(duration) or r["latency"] != _latency_text(latency):
            want = _latency_text(latency)
            raise ValueError(
                f"out {str(path)!r} holds patrols of {r['duration_s']:g} s with latency "
                f"{r['latency']}; this asks {duration:g} s with latency {want}: use another "
                "--out or the same options"
            )
    done = {(r["planner"], r["pedestrians"]) for r in rows}
    path.parent.mkdir(parents=True, exist_ok=True)
    run = simulate or _simulate
    for mode in pedestrians:
        for p in planners:
            if (p, mode) in done:
                continue
            load0 = os.getloadavg()[0]
            metrics, wall = run(p, mode, duration, latency, data_dir, tuple(extra))
            row = patrol_row(p, mode, metrics, wall)
            row.update(
                commit=current_commit(),
                machine=f"{cpu_description()}, {platform.machine()}, {os.cpu_count()} cores",
                load=[round(load0, 2), round(os.getloadavg()[0], 2)],
            )
            with open(path, "a") as f:
                f.write(json.dumps(row) + "\n")
            rows.append(row)
            log(
                f"patrols: {p} {mode}: {row['goals_reached']} goals, {row['collisions']} "
                f"contacts in {duration:g} s ({wall:.0f} s wall)"
            )
    return rows


#: How a patrol ended, as the table says it (a patrol has no last goal: it runs to its limit
#: unless the robot meets a static obstacle, which ends a run).
ENDED = {"time_limit": "ran its {duration:g} s", "collision": "**hit a static obstacle**"}


def _f(v, fmt: str) -> str:
    return "–" if v is None else format(v, fmt)


def markdown(rows: list[dict], note: str = "") -> str:
    """The patrols' table, per pedestrian mode and planner, from the rows alone."""
    if not rows:
        return "# Patrols on BIWI Hotel\n\nNo finished run.\n"
    duration = rows[0]["duration_s"]
    latency = rows[0]["latency"]
    lines = [
        f"# Patrols on BIWI Hotel: {duration:g} s with each RRTX navigator",
        "",
        "`hrnav patrols` (`planner/app/patrols.py`): `hrnav simulate "
        f"{' '.join(PATROL_ARGS)} --time-limit {duration:g} --latency {latency}` with each "
        "navigator, every pedestrian within the 4 m sensor, in a fresh single-threaded process "
        "per run. Contacts are onsets of contact with a person (`collisions`), split by who "
        "moved into whom (docs/simulation.md); a late tick is a planning call longer than "
        "0.1 s.",
        "",
    ]
    commits = sorted({r.get("commit", "unknown") for r in rows})
    machines = sorted({r.get("machine", "unknown") for r in rows})
    loads = [x for r in rows for x in r.get("load", [])]
    lines += [
        f"Measured at commit {', '.join(commits)} on {', '.join(machines)}"
        + (
            f", 1-minute load average {min(loads):.1f}-{max(loads):.1f} over the runs."
            if loads
            else "."
        )  # fmt: skip
        + (f" {note}" if note else ""),
        "",
    ]
    lines += [
        "| pedestrians | planner | how it ended | goals | goals / min | contacts | contacts / min "
        "| robot on person | person on robot | min distance m | time not moving s | side "
        "switches | tick ms median / p95 | late ticks |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    order = {p: i for i, p in enumerate(PATROL_PLANNERS)}
    modes = {m: i for i, m in enumerate(PEDESTRIAN_MODES)}
    for r in sorted(
        rows, key=lambda r: (modes.get(r["pedestrians"], 9), order.get(r["planner"], 9))
    ):
        ended = ENDED.get(r["outcome"], r["outcome"]).format(duration=r["duration_s"])
        lines.append(
            f"| {r['pedestrians']} | {r['planner']} | {ended} | "
            f"{r['goals_reached']} | "
            f"{r['goals_per_minute']:.2f} | {r['collisions']} | {r['contacts_per_minute']:.2f} | "
            f"{r['collisions_robot_on_person']} | {r['collisions_person_on_robot']} | "
            f"{_f(r['min_distance'], '.2f')} | {_f(r['time_not_moving'], '.1f')} | "
            f"{r['side_switches']} | {_f(r['tick_ms_median'], '.1f')} / "
            f"{_f(r['tick_ms_p95'], '.1f')} | {r['ticks_late']} |"
        )
    lines.append("")
    return "\n".join(lines)


def summary(rows: list[dict]) -> str:
    """The README's sentence on the patrols, from the rows alone: the runs a static obstacle
    ended, the range of goals and contacts per minute of the others, and per pedestrian mode
    the navigator with the fewest contacts."""
    hit = [r for r in rows if r["outcome"] == "collision"]
    ran = [r for r in rows if r["outcome"] != "collision"]
    parts = []
    if hit:
        parts.append(
            "A static obstacle ended "
            + ", ".join(
                f"{r['planner']} among {r['pedestrians']} people after {r['goals_reached']} goals"
                for r in hit
            )
            + "."
        )
    if ran:
        g = [r["goals_per_minute"] for r in ran]
        c = [r["contacts_per_minute"] for r in ran]
        parts.append(
            f"The other {len(ran)} runs reached {min(g):.1f}-{max(g):.1f} goals a minute with "
            f"{min(c):.1f}-{max(c):.1f} contacts a minute."
        )
        for mode in PEDESTRIAN_MODES:
            here = [r for r in ran if r["pedestrians"] == mode]
            if here:
                best = min(r["collisions"] for r in here)
                names = [r["planner"] for r in here if r["collisions"] == best]
                parts.append(
                    f"Fewest contacts among {mode} people: {', '.join(names)} ({best} in "
                    f"{here[0]['duration_s'] / 60:g} minutes)."
                )
    return " ".join(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hrnav patrols", description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="the runs' JSON lines (resumed when present)")
    ap.add_argument("--markdown", default=None, help="write the table here")
    ap.add_argument("--duration", type=float, default=600.0, help="simulated seconds (600)")
    ap.add_argument("--latency", default="measured", help="as hrnav simulate's (measured)")
    ap.add_argument("--planners", default=",".join(PATROL_PLANNERS))
    ap.add_argument("--pedestrians", default=",".join(PEDESTRIAN_MODES))
    ap.add_argument("--data-dir", default=None, help="data folder (default: $HRDANGER_DATA)")
    ap.add_argument("--note", default="", help="the machine and its load, for the table")
    ap.add_argument(
        "--report-only", action="store_true", help="render --markdown from --out; run nothing"
    )
    args = ap.parse_args(argv)
    names = lambda s: [x for x in s.replace(" ", "").split(",") if x]  # noqa: E731
    try:
        rows = (
            read_rows(args.out)
            if args.report_only
            else run_patrols(
                args.out,
                names(args.planners),
                names(args.pedestrians),
                args.duration,
                args.latency,
                args.data_dir,
            )
        )
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(markdown(rows, args.note))
    return 0


if __name__ == "__main__":
    sys.exit(main())
