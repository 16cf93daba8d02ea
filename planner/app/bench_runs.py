"""``hrnav bench``: every benchmark of method §13, run ``--runs N`` times, medians and ranges.

One run is :func:`run_once`: the engine benchmarks (:mod:`planner.app.engine_bench`), the
planner benchmarks (:mod:`planner.app.bench`) and, when the data is found, the Hotel replay
ticks, the UCY plaza's and the free Hotel crossing's (``replay_figures``) and the soak run
(:mod:`planner.app.soak`: ten minutes of Hotel patrol in a fresh process, its checks and
per-minute curves as ``soak_*`` figures). :func:`run` repeats it,
each repetition in a fresh process (so that a first call compiles in every run, as it does for
a user), and writes after every run the document :func:`aggregate` makes of the runs so far, so
a long benchmark never loses a finished run::

    {"command": ..., "commit": ..., "date": ..., "machine": ..., "runs": N, "quick": ...,
     "soak_s": ...,
     "load_average": [[1-min load at the start, at the end] per run],
     "steal_share": [share of the cores' running time the host took, per run],
     "other_cpu_share": [share of the cores other processes used, per run],
     "host_sort_ms": [[reference sort at the start, at the end] per run],
     "host_loop_ms": [[reference Python loop at the start, at the end] per run],
     "figures": {key: {"median": m, "min": a, "max": b, "runs": [v1, ..., vN]}}}

(a figure that is a list per run, the race's per-seed times say, has only ``"runs"``). The
README's benchmark table is rendered from that file (:func:`planner.app.results.bench_table`).
``resume=True`` (``hrnav bench --resume``) continues an interrupted file: the runs it holds
(:func:`runs_of`) count, if it was measured at the same commit with the same sizes.
"""

from __future__ import annotations

import datetime
import json
import math
import multiprocessing as mp
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from planner.app import bench as planner_bench
from planner.app import engine_bench, soak
from planner.sim import scenes, simulation

__all__ = [
    "QUICK",
    "ResumeError",
    "aggregate",
    "current_commit",
    "host_check",
    "host_check_markdown",
    "host_speed",
    "run",
    "run_once",
    "runs_of",
    "scalar_figures",
]

#: The smoke run's sizes: every figure exists, none means anything.
QUICK = {
    "planner": dict(
        seeds=1, time_limit=5.0, n_nodes=300, n_ticks=5, plaza=(2, 4), growth=(2_000, 500)
    ),
    "replay": dict(n_nodes=300, time_limit=1.0),
    "crossing": dict(crossing_nodes=300, crossing_time_limit=8.0, crossing_seeds=1),
    "soak_s": 0.0,  # the soak has its own test (tests/planner/app/test_soak.py)
}
FULL = {
    "planner": {},
    "replay": dict(n_nodes=3000, time_limit=6.0),
    "crossing": {},
    "soak_s": 600.0,
}


def soak_seconds(quick: bool, soak_s: float | None) -> float:
    """The soak's simulated seconds: ``soak_s``, else the size's default (0 skips it)."""
    if soak_s is None:
        return (QUICK if quick else FULL)["soak_s"]
    if not math.isfinite(soak_s) or soak_s < 0:
        raise ValueError(f"soak must be finite and >= 0, got {soak_s}")
    return float(soak_s)


def _say(message: str) -> None:
    print(f"bench: {message}", file=sys.stderr, flush=True)


def run_once(
    quick: bool = False, soak_s: float | None = None, soak_plot=None, soak_json=None
) -> dict:
    """One run of every benchmark; returns the figures (JSON-ready). ``soak_s``: the soak's
    simulated seconds (default: the size's); ``soak_plot``: draw its curve there;
    ``soak_json``: write its whole result there (:func:`planner.app.soak.write_json`, with the
    machine, the load average over the soak, the commit and the date as its note)."""
    sizes = QUICK if quick else FULL
    soak_s = soak_seconds(quick, soak_s)
    figures: dict = {}
    _say(f"running {engine_bench.__name__} ...")
    figures.update(engine_bench.run(quick=quick))
    _say(f"running {planner_bench.__name__} ...")
    figures.update(planner_bench.run(**sizes["planner"]))
    # method §13's replay measurement: a BIWI Hotel replay with every pedestrian in range, on a
    # 3,000-node graph (needs the dataset; skipped with a note when it is absent)
    try:
        data = scenes.resolve_data_dir(None)
    except (ValueError, FileNotFoundError) as e:
        _say(f"Hotel replay ticks skipped ({e})")
    else:
        _say("Hotel replay ticks (every pedestrian in range) ...")
        # the host's speed where it matters most: the per-tick times follow it (docs/engine.md)
        sort_ms, loop_ms = host_speed()
        figures["host_sort_ms_before_replay"] = sort_ms
        figures["host_loop_ms_before_replay"] = loop_ms
        replay = hotel_replay_ticks(data, quick)
        figures.update({f"hotel_replay_{k}": v for k, v in replay.items()})
        _say("UCY plaza replay ticks and the free Hotel crossing ...")
        figures.update(planner_bench.replay_figures(data, **sizes["replay"], **sizes["crossing"]))
        if soak_s > 0:
            _say(f"soak, {soak_s:g} s of Hotel patrol ...")
            load_before = os.getloadavg()[0]
            result = soak.run_soak(soak_s, data_dir=str(data))
            _say(soak.format_curve(result["metrics"]))
            figures.update({f"soak_{k}": v for k, v in result["checks"].items()})
            for key in (
                "tick_ms_p95_per_minute",
                "tick_ms_per_minute_at_equal_load",
                "graph_nodes_per_minute",
                "rss_mb_per_minute",
            ):
                figures[f"soak_{key}"] = result["metrics"][key]
            figures["soak_wall_s"], figures["soak_cpu_s"] = result["wall_s"], result["cpu_s"]
            if soak_plot:
                soak.plot_soak(result, soak_plot)
            if soak_json:
                soak.write_json(result, soak_json, soak_note(load_before, os.getloadavg()[0]))
    return figures


def hotel_replay_ticks(data, quick: bool = False) -> dict:
    """Method §13's replay measurement: the BIWI Hotel replay from t0 = 640 s with every
    pedestrian in range (:func:`planner.sim.simulation.tick_timing`), at the benchmark's replay
    sizes (3,000 nodes, 6 s; ``quick``: the smoke run's) from the data folder ``data``."""
    sizes = (QUICK if quick else FULL)["replay"]
    cfg = simulation.RunConfig(t0=640.0, time_limit=sizes["time_limit"])
    return simulation.tick_timing(scenes.biwi_hotel(data), cfg, n_nodes=sizes["n_nodes"])


def soak_note(load_before: float, load_after: float) -> str:
    """The soak report's note: the machine, the 1-minute load average at the soak's start and
    end, the commit and the date."""
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d")
    return (
        f"Measured by `hrnav bench` on {engine_bench.machine()}, 1-minute load average "
        f"{load_before:.1f} at the start and {load_after:.1f} at the end, at commit "
        f"{current_commit()}, {date}."
    )


def _is_number(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def aggregate(runs: list[dict], meta: dict | None = None) -> dict:
    """The ``bench.json`` document of ``runs`` (each :func:`run_once`'s figures): per numeric
    figure its median, min and max over the runs (NaN runs left out of them) and the values;
    strings that are the same in every run (``machine``) and flags go to the top level."""
    doc = dict(meta or {})
    doc["runs"] = len(runs)
    figures: dict = {}
    keys = list(dict.fromkeys(k for r in runs for k in r))
    for key in keys:
        values = [r.get(key) for r in runs]
        if all(_is_number(v) for v in values):
            vals = [float(v) for v in values]
            ok = [v for v in vals if not math.isnan(v)]
            figures[key] = {
                "median": float(np.median(ok)) if ok else math.nan,
                "min": min(ok) if ok else math.nan,
                "max": max(ok) if ok else math.nan,
                "runs": vals,
            }
        elif all(isinstance(v, (str, bool)) for v in values) and len(set(values)) == 1:
            doc.setdefault(key, values[0])
        else:
            figures[key] = {"runs": values}
    doc["figures"] = figures
    return doc


#: The top-level keys of a ``bench.json`` document that describe the measurement, not a run.
#: The host's state recorded per run: the 1-minute load average at the start and the end, the
#: steal share (:func:`steal_share`), the other processes' share (:func:`other_cpu_share`) and
#: the host's speed at the start and the end (:func:`host_speed`'s two reference times).
HOST_KEYS = ("load_average", "steal_share", "other_cpu_share", "host_sort_ms", "host_loop_ms")

META_KEYS = ("command", "commit", "date", *HOST_KEYS, "runs", "soak_s", "figures")


def cpu_times() -> tuple[int, int] | None:
    """``(steal, busy)`` CPU time of the whole machine so far, in clock ticks, from the first
    line of ``/proc/stat`` (None where there is none): ``busy`` is the time its cores ran
    anything (user, nice, system, irq, softirq; not idle, iowait or steal). On a virtual
    machine the steal is the time they were ready to run but the host ran something else."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return None
    if not fields or fields[0] != "cpu" or len(fields) < 9:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[1:9])
    return steal, user + nice + system + irq + softirq


def steal_share(before: tuple[int, int] | None, after: tuple[int, int] | None) -> float | None:
    """The share of the cores' running time the host took between two :func:`cpu_times`
    readings, ``steal / (busy + steal)``: the same code runs slower by about
    ``1 / (1 - share)``, which the load average does not show (a stolen core still counts as
    running)."""
    if before is None or after is None:
        return None
    steal, busy = after[0] - before[0], after[1] - before[1]
    return steal / (steal + busy) if steal + busy > 0 else None


#: :func:`host_speed`'s workloads: a NumPy sort of this many float64, a Python loop of this
#: many integer additions.
HOST_SORT_N = 1_000_000
HOST_LOOP_N = 1_000_000


def host_speed(
    repeats: int = 5, clock: Callable[[], float] = time.perf_counter
) -> tuple[float, float]:
    """``(sort_ms, loop_ms)``: the medians of ``repeats`` timings of two fixed workloads outside
    the project's code, a NumPy sort of :data:`HOST_SORT_N` float64 (vector code and memory)
    and a Python loop of :data:`HOST_LOOP_N` integer additions (the interpreter, which the
    replanning tick leans on most). They read the host's speed, which neither the load average
    nor the steal shows: on a virtual machine the same cores can run the same code at half the
    speed, or less, with both at zero, and every absolute time of a run moves with it.
    ``clock``: seconds, monotonic."""
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    x = np.random.default_rng(0).random(HOST_SORT_N)
    sorts, loops = [], []
    for _ in range(repeats):
        t = clock()
        np.sort(x)
        sorts.append(clock() - t)
        t = clock()
        total = 0
        for i in range(HOST_LOOP_N):
            total += i
        loops.append(clock() - t)
    return 1e3 * float(np.median(sorts)), 1e3 * float(np.median(loops))


def host_check_once(quick: bool = False) -> dict:
    """One process of :func:`host_check`: :func:`host_speed`, the benchmark's Hotel replay ticks
    (its replay sizes; ``quick``: the smoke run's), :func:`host_speed` again. Returns
    ``sort_ms`` and ``loop_ms`` (``[before, after]``), ``tick_ms_median``, ``tick_ms_p95``."""
    data = scenes.resolve_data_dir(None)
    before = host_speed()
    replay = hotel_replay_ticks(data, quick)
    after = host_speed()
    return {
        "sort_ms": [before[0], after[0]],
        "loop_ms": [before[1], after[1]],
        "tick_ms_median": replay["tick_ms_median"],
        "tick_ms_p95": replay["tick_ms_p95"],
    }


def host_check(
    path,
    runs: int = 12,
    quick: bool = False,
    once: Callable[[bool], dict] = host_check_once,
    fresh_process: bool = True,
) -> list[dict]:
    """Whether the host's speed readings (:func:`host_speed`) follow the replanning tick:
    ``runs`` processes of :func:`host_check_once` (each fresh, so each compiles as a
    benchmark run does), one JSON line per process appended to ``path`` as it ends (the rows
    already there count, so an interrupted check resumes). Returns the rows;
    :func:`host_check_markdown` sums them up."""
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    path = Path(path)
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    for i in range(len(rows), runs):
        _say(f"host check {i + 1} of {runs}")
        if fresh_process:
            with mp.get_context("spawn").Pool(1) as pool:
                row = pool.apply(once, (quick,))
        else:
            row = once(quick)
        with open(path, "a") as f:
            f.write(json.dumps(row) + "\n")
        rows.append(row)
    return rows[:runs]


def host_check_markdown(rows: list[dict]) -> str:
    """The rows of :func:`host_check` as a Markdown table, with the correlation of the tick's
    median with each workload's mean reading (the two around its ticks)."""
    out = [
        "| process | sort (ms) before / after | loop (ms) before / after | tick median (ms) | "
        "tick p95 (ms) |",
        "|---:|---|---|---:|---:|",
    ]
    for i, r in enumerate(rows, start=1):
        (s0, s1), (l0, l1) = r["sort_ms"], r["loop_ms"]
        out.append(
            f"| {i} | {s0:.1f} / {s1:.1f} | {l0:.0f} / {l1:.0f} | {r['tick_ms_median']:.1f} | "
            f"{r['tick_ms_p95']:.1f} |"
        )
    tick = np.array([r["tick_ms_median"] for r in rows])
    parts, spans = [], []
    for name in ("sort", "loop"):
        x = np.array([np.mean(r[f"{name}_ms"]) for r in rows])
        ok = len(rows) > 1 and np.std(x) > 0 and np.std(tick) > 0
        corr = f"{np.corrcoef(x, tick)[0, 1]:.2f}" if ok else "undefined"
        parts.append(f"{corr} with the {name}'s mean reading")
        spans.append(f"the {name}'s {x.min():.1f}-{x.max():.1f} ms ({x.max() / x.min():.2f}x)")
    out += [
        "",
        f"The tick's median correlates {parts[0]} and {parts[1]} ({len(rows)} processes). "
        f"The mean readings spanned {spans[0]} and {spans[1]}, the tick's median "
        f"{tick.min():.1f}-{tick.max():.1f} ms: a correlation says something only where the "
        "host's speed varied more than the tick's own spread.",
    ]
    return "\n".join(out) + "\n"


def own_cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (a fresh-process run's
    worker and what it ran), user and system."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def other_cpu_share(
    before: tuple[int, int] | None,
    after: tuple[int, int] | None,
    own_s: float,
    wall_s: float,
    cores: int | None = None,
) -> float | None:
    """The share of the machine's cores that other processes used while a run took
    ``wall_s`` seconds and ``own_s`` CPU seconds (:func:`own_cpu_s`): the machine's busy time
    between two :func:`cpu_times` readings less the run's own, over ``wall_s x cores``. This is
    what the load average stands in for, without counting the benchmark's own threads."""
    cores = cores or os.cpu_count() or 1
    if before is None or after is None or wall_s <= 0:
        return None
    busy_s = (after[1] - before[1]) / os.sysconf("SC_CLK_TCK")
    return max(0.0, busy_s - own_s) / (wall_s * cores)


def runs_of(doc: dict) -> list[dict]:
    """The per-run figures a ``bench.json`` document was aggregated from (the inverse of
    :func:`aggregate`: ``runs_of(aggregate(runs)) == runs`` up to figures missing from a run)."""
    n = doc["runs"]
    shared = {k: v for k, v in doc.items() if k not in META_KEYS}
    runs: list[dict] = [dict(shared) for _ in range(n)]
    for key, fig in doc["figures"].items():
        values = fig["runs"]
        if len(values) != n:
            raise ValueError(f"figure {key!r} has {len(values)} runs, the document says {n}")
        for run, v in zip(runs, values):
            if v is not None:
                run[key] = v
    return runs


def scalar_figures(doc: dict) -> dict:
    """``key -> median`` of every figure of a ``bench.json`` document that has one."""
    return {k: v["median"] for k, v in doc["figures"].items() if "median" in v}


#: What the benchmarks write themselves: a change there leaves the measured code as it was.
RESULT_PATHS = ("docs/results", "docs/figures")


def current_commit(root: str | Path | None = None) -> str:
    """The commit of the checkout ``root`` (default: this one), with ``-dirty`` when its code
    has uncommitted changes (the files the benchmarks write, :data:`RESULT_PATHS`, do not
    count), else ``unknown``."""
    root = Path(__file__).resolve().parents[2] if root is None else Path(root)
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", "."]
            + [f":(exclude){p}" for p in RESULT_PATHS],
            cwd=root,
            capture_output=True,
            text=True,
        )
    except OSError:
        return "unknown"
    if sha.returncode != 0:
        return "unknown"
    return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


class ResumeError(ValueError):
    """A ``bench.json`` that cannot be resumed (another commit, other sizes, too many runs)."""


def _resumed(json_path, meta: dict) -> tuple[list[dict], dict]:
    """The runs and the host's state per run (:data:`HOST_KEYS`) an interrupted ``json_path``
    holds (none if it is absent),
    checked to have been measured at this commit with these sizes."""
    if meta["commit"].endswith("-dirty") or meta["commit"] == "unknown":
        raise ResumeError(
            f"cannot resume {json_path}: commit {meta['commit']!r} does not pin the code measured"
        )
    path = Path(json_path)
    if not path.exists():
        return [], {k: [] for k in HOST_KEYS}
    doc = json.loads(path.read_text())
    for key in ("commit", "quick", "soak_s"):
        if doc.get(key) != meta[key]:
            raise ResumeError(
                f"cannot resume {path}: its {key} is {doc.get(key)!r}, this run's is "
                f"{meta[key]!r} (measure afresh without --resume)"
            )
    return runs_of(doc), {k: list(doc.get(k, [])) for k in HOST_KEYS}


def run(
    runs: int = 1,
    quick: bool = False,
    json_path: str | Path | None = None,
    command: str = "hrnav bench",
    write: Callable[[Path, dict], None] | None = None,
    resume: bool = False,
    once: Callable[..., dict] = run_once,
    fresh_process: bool | None = None,
    soak: float | None = None,
    soak_plot: str | None = None,
    soak_json: str | None = None,
) -> dict:
    """Run the benchmarks ``runs`` times and return the aggregated document; with
    ``json_path``, (re)write it after every run.

    Args:
      runs: how many runs the document holds at the end.
      resume: continue ``json_path``'s runs (same commit, same sizes) up to ``runs``.
      once: one run (``quick, soak_s=, soak_plot=`` -> figures); the benchmarks by default.
      fresh_process: each run in a fresh interpreter (default: when ``runs > 1``), so that its
        first calls compile as a user's do.
      soak: the soak's simulated seconds (default 600, 0 with ``quick``; 0 skips it).
      soak_plot: draw the soak curve of each run there.
      soak_json: write each run's soak result there (the last run's stays).
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if resume and json_path is None:
        raise ValueError("resume needs json_path, got None")
    meta = {
        "command": command,
        "commit": current_commit(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
        "machine": engine_bench.machine(),
        "quick": quick,
        "soak_s": soak_seconds(quick, soak),
        **{k: [] for k in HOST_KEYS},
    }
    options = {"soak_s": meta["soak_s"], "soak_plot": soak_plot, "soak_json": soak_json}
    results: list[dict] = []
    if resume:
        results, host = _resumed(json_path, meta)
        meta.update(host)
        if len(results) > runs:
            raise ResumeError(f"{json_path} holds {len(results)} runs already, more than {runs}")
        _say(f"resuming {json_path}: {len(results)} of {runs} runs done")
    fresh = runs > 1 if fresh_process is None else fresh_process
    doc: dict = aggregate(results, meta) if results else {}
    for i in range(len(results), runs):
        speed = host_speed()
        start, ticks, own, wall = os.getloadavg()[0], cpu_times(), own_cpu_s(), time.monotonic()
        if not fresh:
            figures = once(quick, **options)
        else:
            _say(f"run {i + 1} of {runs}, in a fresh process")
            # spawn: a fresh interpreter, so compilation is counted in every run
            with mp.get_context("spawn").Pool(1) as pool:
                figures = pool.apply(once, (quick,), options)
        after = cpu_times()
        meta["load_average"].append([start, os.getloadavg()[0]])
        meta["steal_share"].append(steal_share(ticks, after))
        meta["other_cpu_share"].append(
            other_cpu_share(ticks, after, own_cpu_s() - own, time.monotonic() - wall)
        )
        speed_after = host_speed()
        meta["host_sort_ms"].append([speed[0], speed_after[0]])
        meta["host_loop_ms"].append([speed[1], speed_after[1]])
        results.append(figures)
        doc = aggregate(results, meta)
        if json_path is not None:
            (write or _write)(Path(json_path), doc)
    return doc


def _write(path: Path, doc: dict) -> None:
    soak.write_json_atomic(path, doc)
