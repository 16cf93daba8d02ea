"""Results files rendered from the data the code writes: ``hrnav results [--check]``.

Every figure the README and ``docs/`` publish traces to a file a command writes (its *source*:
``docs/results/bench.json``, ``evaluation.json``, ``experiment.csv``,
``data/models/summary.json``, ``reactive_ade.json``, ``eth-ucy.json``, ``soak.json``,
``scaling.jsonl``). A committed Markdown file
names what is generated in it with HTML comments, which Markdown does not show:

- a **block** ``<!-- begin NAME -->`` ... ``<!-- end NAME -->``: the lines between are the output
  of the block's renderer (a table, say);
- an **inline value** ``<!--{EXPR}-->TEXT<!--/-->``: ``TEXT`` is ``"{EXPR}".format_map(context)``,
  a number in a sentence, e.g. ``<!--{bench[pdi_sm_f32_vs_numpy]:.0f}-->35<!--/-->``;
- or the whole file, for a file that is all tables (``docs/results/evaluation.md``).

:data:`RESULTS` lists the rendered files, :data:`SOURCES` the data files with the commands that
write them. ``hrnav results`` re-renders every file from its sources (nothing is re-measured);
``--check`` only reports the files that differ, and ``tests/planner/app/test_results.py`` fails
on any difference, so a committed figure cannot drift from its data. A new results file joins by
one :class:`Rendered` entry (and a :class:`Source` for new data): a block renderer is a function
of the context, the dict of every source's names.

The benchmark table: :data:`BENCH_TABLE`, one :class:`BenchRow` ``(key, label, target)`` per
figure of ``hrnav bench``, rendered by :func:`bench_table` from ``bench.json``'s medians and
ranges over the runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from hrdanger.datasets import benchmark as ethucy_benchmark
from hrdanger.datasets import evaluate
from planner.app import bench as planner_bench
from planner.app import benchmark, benchmark_report, claims, experiment, patrols, soak

__all__ = [
    "BENCH_TABLE",
    "RESULTS",
    "SOURCES",
    "BenchRow",
    "Rendered",
    "Source",
    "bench_header",
    "bench_table",
    "load_context",
    "may_be_infinite",
    "measured_by",
    "main",
    "render",
    "render_text",
    "repository_root",
    "stale",
    "target_met",
    "update",
]

BLOCK = re.compile(
    r"(<!-- begin (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- end (?P=name) -->)", re.S
)
VALUE = re.compile(r"<!--\{(?P<expr>[^{}\n]+?)\}-->(?P<text>[^\n]*?)<!--/-->")


def render_text(text: str, context: Mapping, blocks: Mapping[str, Callable[[Mapping], str]]) -> str:
    """``text`` with every block replaced by its renderer's output and every inline value by
    its expression formatted over ``context`` (the markers stay, so the text renders again)."""

    def block(m: re.Match) -> str:
        name = m["name"]
        if name not in blocks:
            raise KeyError(f"no renderer for the block {name!r} (known: {sorted(blocks)})")
        body = blocks[name](context).rstrip("\n") + "\n"
        return m.group(1) + body + m.group(4)

    def value(m: re.Match) -> str:
        expr = m["expr"]
        return f"<!--{{{expr}}}-->" + ("{" + expr + "}").format_map(context) + "<!--/-->"

    return VALUE.sub(value, BLOCK.sub(block, text))


# --- sources ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Source:
    """A data file a command writes, and what its names are in a rendering context."""

    name: str
    path: str  # relative to the repository root
    command: str  # the command that writes it
    load: Callable[[Path], dict]  # the file -> context entries


def _load_bench(path: Path) -> dict:
    doc = json.loads(path.read_text())
    figures = doc["figures"]
    pick = lambda stat: {k: v[stat] for k, v in figures.items() if stat in v}  # noqa: E731
    return {
        "bench_json": doc,
        "bench": pick("median"),
        "bench_min": pick("min"),
        "bench_max": pick("max"),
        "bench_meta": {k: v for k, v in doc.items() if k != "figures"},
    }


def _load_evaluation(path: Path) -> dict:
    return {"evaluation": json.loads(path.read_text())}


def _load_summary(path: Path) -> dict:
    return {"summary": json.loads(path.read_text())}


def _load_reactive_ade(path: Path) -> dict:
    return {"reactive_ade": json.loads(path.read_text())}


def _load_ethucy(path: Path) -> dict:
    return {"ethucy": json.loads(path.read_text())}


def _load_soak(path: Path) -> dict:
    return {"soak": json.loads(path.read_text())}


def _load_scaling(path: Path) -> dict:
    return {"scaling": [json.loads(line) for line in path.read_text().splitlines() if line]}


def _load_experiment(path: Path) -> dict:
    rows = experiment.read_results(path)
    return {"experiment_rows": rows, "exp": experiment.statistics(rows)}


#: The costs of the GMM rerun (``docs/results/experiment-gmm.csv``).
GMM_RERUN_COSTS = ("length", "danger-sm", "danger-gmm", "danger-gmm-line")


def _load_experiment_gmm(path: Path) -> dict:
    rows = experiment.read_results(path)
    return {
        "experiment_gmm_rows": rows,
        "gmm": experiment.statistics(rows, GMM_RERUN_COSTS),
    }


def _load_benchmark(path: Path) -> dict:
    doc = benchmark_report.load(path.parent)
    figures = path.parent / "figures.json"
    return {
        "benchmark_doc": doc,
        "claims": claims.judge(doc["rows"]),
        "beaten": claims.beaten(doc["rows"]),
        "benchmark_figures": json.loads(figures.read_text()) if figures.exists() else {},
    }


def _load_patrols(path: Path) -> dict:
    return {"patrol_rows": patrols.read_rows(path)}


#: What the committed patrols' rows cannot say themselves.
PATROL_NOTE = (
    "`-dirty`: the reporting code of the checkout was being edited while they ran; the "
    "planners and the simulation were e4d57fc's. Each run was pinned to one core, while the "
    "benchmark ran on the other; the load average counts both, and some test runs at the "
    "lowest priority."
)

#: The commands of the social-navigation benchmark, in order, into one folder.
BENCHMARK_COMMAND = (
    "hrnav benchmark ... --latency measured --out docs/results/benchmark (the commands of "
    "docs/results/benchmark/run.json, in order), then hrnav figures --benchmark "
    "docs/results/benchmark"
)

SOURCES = {
    s.name: s
    for s in (
        Source(
            "bench",
            "docs/results/bench.json",
            "hrnav bench --runs 5 --json docs/results/bench.json",
            _load_bench,
        ),
        Source(
            "evaluation",
            "docs/results/evaluation.json",
            'hrnav evaluate --data-dir "$HRDANGER_DATA" --out docs/results/evaluation.md',
            _load_evaluation,
        ),
        Source(
            "summary",
            "data/models/summary.json",
            'hrnav fit --data-dir "$HRDANGER_DATA"',
            _load_summary,
        ),
        Source(
            "reactive_ade",
            "docs/results/reactive_ade.json",
            'hrnav benchmark --data-dir "$HRDANGER_DATA" --pedestrian-ade '
            "docs/results/reactive_ade.md",
            _load_reactive_ade,
        ),
        Source(
            "ethucy",
            "docs/results/eth-ucy.json",
            'hrnav evaluate --benchmark eth-ucy --data-dir "$HRDANGER_DATA" (--resume adds '
            "missing scenes)",
            _load_ethucy,
        ),
        Source(
            "soak",
            "docs/results/soak.json",
            "hrnav bench --runs 5 --json docs/results/bench.json --soak-json "
            "docs/results/soak.json --soak-plot docs/figures/soak.png (the last run's soak)",
            _load_soak,
        ),
        Source(
            "scaling",
            "docs/results/scaling.jsonl",
            "hrnav bench --scaling docs/results/scaling.jsonl",
            _load_scaling,
        ),
        Source(
            "experiment",
            "docs/results/experiment.csv",
            'hrnav experiment --data-dir "$HRDANGER_DATA" --pairs 50 --out out/experiment-full '
            "(its results.csv, copied)",
            _load_experiment,
        ),
        Source(
            "experiment_gmm",
            "docs/results/experiment-gmm.csv",
            'hrnav experiment --data-dir "$HRDANGER_DATA" --pairs 50 --costs '
            f"{','.join(GMM_RERUN_COSTS)} --out out/experiment-gmm (its results.csv, copied)",
            _load_experiment_gmm,
        ),
        Source(
            "benchmark",
            "docs/results/benchmark/results.csv",
            BENCHMARK_COMMAND,
            _load_benchmark,
        ),
        Source(
            "patrols",
            "docs/results/patrols.jsonl",
            "hrnav patrols --out docs/results/patrols.jsonl --markdown docs/results/patrols.md",
            _load_patrols,
        ),
    )
}


def load_context(root: Path, names: Sequence[str]) -> dict:
    """The context of the sources ``names``, read from ``root``."""
    context: dict = {}
    for name in names:
        source = SOURCES[name]
        context.update(source.load(Path(root) / source.path))
    return context


# --- the benchmark table ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class BenchRow:
    """One figure of the README's benchmark table.

    Attributes:
      key: the ``hrnav bench`` JSON key.
      label: what the figure measures, as the table shows it (Markdown).
      target: ``">= 20"``, ``"<= 30"``, ``"== 0"`` or ``None``.
      fmt: format of the value (after ``scale``), e.g. ``"{:.0f}x"``.
      scale: multiplies the value before formatting (``1e-6`` for millions).
      cpu: show the ``key + "_cpu"`` figure (the same ratio in process CPU time) beside it.
      since: the commit from which ``hrnav bench`` measures the figure as the label says (it
        appeared, or its baseline changed, there); a ``bench.json`` measured at a commit that
        does not descend from it shows "not measured" in this row instead of a stale value.
    """

    key: str
    label: str
    target: str | None = None
    fmt: str = "{:.3g}"
    scale: float = 1.0
    cpu: bool = False
    since: str | None = None

    def format(self, value: float) -> str:
        if isinstance(value, (int, float)) and math.isinf(value) and may_be_infinite(self.key):
            return (
                "inf (a planner did not reach the path within its limit)" if value > 0 else "-inf"
            )
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            return str(value)
        return self.fmt.format(value * self.scale)


#: The figures that may be infinite: a race's time to a path is ``inf`` when the planner does
#: not reach the path within its time limit, and a ratio over it is then ``inf`` or 0; the free
#: crossing's time ratio is ``inf`` when the robot does not reach the goal.
INFINITE_ALLOWED = re.compile(r"^((rrtx|ompl).*_time|race_.*_times?_s|hotel_crossing_time_ratio)")


def may_be_infinite(key: str) -> bool:
    """Whether the ``hrnav bench`` figure ``key`` may be ``inf`` ("not reached within the
    limit"); every other figure is finite."""
    return INFINITE_ALLOWED.match(key) is not None


#: The commit from which the race is against OMPL set up as its users do, on three maps, and the
#: growth, plaza and crossing figures exist.
FAIR_RACE = "8e2b171"

#: The commit from which the erf roofline is the summed one (``engine_bench.erf_sum``, the
#: arithmetic of one ``erf`` a point) and the array form is reported beside it.
SUMMED_ROOFLINE = "20fbcbe"

#: The commit from which the path danger indices pad an odd batch (``numerics.even_batch``).
ODD_BATCH = "b988ac3"

#: The README's benchmark table, in its order. A benchmark that adds a figure adds its row here.
BENCH_TABLE: list[BenchRow] = [
    BenchRow(
        "pdi_sm_f32_vs_numpy",
        "SM edge costs, float32, 200,000 segments x 5 humans, ds = 0.1 m, union, the eager gated "
        "`hd.edge_costs`: vs the gated float32 NumPy/SciPy reference",
        ">= 20",
        "{:.0f}x",
        cpu=True,
    ),
    BenchRow("pdi_sm_f32_ms", "the same call: wall time", None, "{:.1f} ms"),
    BenchRow(
        "pdi_sm_f32_vs_erf_roofline",
        "the same call vs the erf roofline over the points it evaluates (the gated pairs' "
        "samples; the call also gates every pair)",
        None,
        "{:.2f}",
        cpu=True,
        since=SUMMED_ROOFLINE,
    ),
    BenchRow(
        "pdi_sm_f32_dense_kernel_vs_erf_roofline",
        "the dense edge-cost kernel (every pair: the path under `jit`/`grad`) vs the erf "
        "roofline over all the batch's points",
        None,
        "{:.2f}",
        since=SUMMED_ROOFLINE,
    ),
    BenchRow(
        "pdi_sm_dense_vs_numpy",
        "the dense path, `jax.jit(hd.path_danger_index)` on 1,000,000 human-frame segments "
        "(float32, SM, 0.1-1.5 m): vs the vectorised float32 NumPy/SciPy PDI",
        ">= 20",
        "{:.0f}x",
        cpu=True,
    ),
    BenchRow(
        "pdi_sm_dense_vs_erf_roofline",
        "the dense path vs the erf roofline over its sample points (a jitted `sum(erf(x))`: "
        "the arithmetic of one `erf` a point)",
        ">= 0.5",
        "{:.2f}",
        cpu=True,
        since=SUMMED_ROOFLINE,
    ),
    BenchRow(
        "pdi_sm_dense_odd_vs_even",
        "the dense path on one segment fewer (999,999: an odd batch, which the engine pads by "
        "one copied segment, as XLA's CPU loop over an odd length runs as scalar code) over its "
        "time on the even batch",
        None,
        "{:.2f}",
        since=ODD_BATCH,
    ),
    BenchRow(
        "pdi_sm_dense_vs_erf_array",
        "the same vs a jitted `erf` that writes an array of its points (the roofline of "
        "earlier tables: 2-12 ms for the same erfs, as its 38 MB output is reused or fresh "
        "memory)",
        None,
        "{:.2f}",
        since=SUMMED_ROOFLINE,
    ),
    BenchRow(
        "pdi_gmr_f32_pairs_per_s",
        "GMR edge costs, same batch: segment-human pairs/s",
        None,
        "{:.1f} M",
        1e-6,
    ),
    BenchRow(
        "pdi_gmm_f32_pairs_per_s",
        "GMM edge costs, same batch: segment-human pairs/s",
        None,
        "{:.1f} M",
        1e-6,
    ),
    BenchRow(
        "em_vs_sklearn_k3",
        "EM, 20,000 points, 100 iterations, float64, K = 3, steady state (compiled): vs "
        "scikit-learn from the same k-means labels",
        ">= 5",
        "{:.1f}x",
        cpu=True,
    ),
    BenchRow("em_vs_sklearn_k6", "the same, K = 6", ">= 5", "{:.1f}x", cpu=True),
    BenchRow("em_vs_sklearn_k9", "the same, K = 9", ">= 5", "{:.1f}x", cpu=True),
    BenchRow(
        "em_vs_sklearn_d3_k6",
        "the same on 3-D points (`fit_gmm` in any dimension), K = 6",
        ">= 5",
        "{:.1f}x",
        cpu=True,
    ),
    BenchRow("em_vs_sklearn_d6_k6", "the same on 6-D points, K = 6", ">= 5", "{:.1f}x", cpu=True),
    BenchRow(
        "em_vs_sklearn_k6_first_call",
        "EM, K = 6, a one-off fit: JAX's first call, compilation included, vs scikit-learn",
        None,
        "{:.2f}x",
    ),
    BenchRow("em_k6_compile_s", "JAX's compilation time of that first call", None, "{:.2f} s"),
    BenchRow(
        "steady_state_compiles",
        "XLA compilations in 600 edge-cost calls of changing sizes after `hd.warm_up`",
        "== 0",
        "{:.0f}",
    ),
    BenchRow(
        "rrtx_vs_ompl_time_ratio",
        "static race, time to a path within 0.2 % of the optimum, OMPL RRT* / RRTX, median of 10 "
        "seeds, smallest over the Hotel, one-disc and narrow-gap maps, OMPL set up as its users do",
        ">= 1",
        "{:.2f}x",
        since=FAIR_RACE,
    ),
    BenchRow(
        "rrtx_vs_ompl_informed_time_ratio",
        "the same against OMPL's Informed RRT*",
        None,
        "{:.3f}x",
        since=FAIR_RACE,
    ),
    BenchRow(
        "nodes_per_s_2d",
        "graph growth, static 2-D, length cost, to 20,000 nodes: nodes/s",
        ">= 20000",
        "{:,.0f}",
        since=FAIR_RACE,
    ),
    BenchRow(
        "nodes_per_s_spacetime_danger",
        "graph growth, space-time, SM danger, six walkers, to 5,000 nodes: nodes/s",
        ">= 10000",
        "{:,.0f}",
        since=FAIR_RACE,
    ),
    BenchRow(
        "tick_median_ms",
        "space-time replanning tick (`set_humans` + `reduce`), 3,000 nodes, 6 walkers, SM "
        "danger: median",
        "<= 30",
        "{:.1f} ms",
    ),
    BenchRow("tick_p95_ms", "the same: p95", "<= 100", "{:.1f} ms"),
    BenchRow("nodes_per_s", "graph growth while building that graph: nodes/s", None, "{:,.0f}"),
    BenchRow(
        "hotel_replay_tick_ms_median",
        "BIWI Hotel replay (t0 = 640 s), every pedestrian in range, 3,000 nodes, SM danger: whole "
        "tick median",
        "<= 15",
        "{:.1f} ms",
    ),
    BenchRow("hotel_replay_tick_ms_p95", "the same: p95", "<= 50", "{:.1f} ms"),
    BenchRow(
        "univ_replay_tick_ms_median",
        "UCY university plaza replay (`ucy-students03`), 3,000 nodes, every pedestrian within the "
        "4 m sensor: whole tick median",
        "<= 30",
        "{:.1f} ms",
        since=FAIR_RACE,
    ),
    BenchRow("univ_replay_tick_ms_p95", "the same: p95", "<= 100", "{:.1f} ms", since=FAIR_RACE),
    BenchRow(
        "univ_replay_all_tick_ms_p95",
        "the same with every pedestrian of the plaza sensed: p95",
        "<= 100",
        "{:.1f} ms",
        since=FAIR_RACE,
    ),
    BenchRow(
        "hotel_crossing_time_ratio_danger",
        "free Hotel crossing (start 0,-9, goal 0,3.5, t0 = 5 s), SM danger: time to goal over the "
        "straight-line time at v_max",
        "<= 1.3",
        "{:.2f}",
        since=FAIR_RACE,
    ),
    BenchRow(
        "hotel_crossing_time_ratio_length",
        "the same with the length cost",
        "<= 1.3",
        "{:.2f}",
        since=FAIR_RACE,
    ),
]

_OPS = {
    ">=": lambda a, b: a >= b,
    "<=": lambda a, b: a <= b,
    "==": lambda a, b: a == b,
}


def target_met(target: str, value: float) -> bool:
    """Whether ``value`` meets ``target`` (``">= 20"``, ``"<= 30"``, ``"== 0"``)."""
    op, _, bound = target.partition(" ")
    if op not in _OPS:
        raise ValueError(f"target must start with one of {sorted(_OPS)}, got {target!r}")
    return bool(_OPS[op](value, float(bound)))


def measured_by(doc: Mapping, row: BenchRow, root: Path | None = None) -> bool:
    """Whether ``doc`` (a ``bench.json`` document) measured ``row``'s figure as the row means it:
    its commit descends from ``row.since`` (``git merge-base --is-ancestor``; always without a
    ``since``)."""
    if row.since is None:
        return True
    commit = str(doc.get("commit", "")).removesuffix("-dirty")
    root = repository_root() if root is None else Path(root)
    proc = subprocess.run(
        ["git", "merge-base", "--is-ancestor", row.since, commit],
        cwd=root,
        capture_output=True,
        text=True,
    )
    if proc.returncode not in (0, 1):
        raise ValueError(
            f"cannot tell whether bench.json's commit {commit!r} descends from {row.since!r} "
            f"(row {row.key!r}): {proc.stderr.strip()}"
        )
    return proc.returncode == 0


def bench_table(doc: Mapping, rows: Sequence[BenchRow] | None = None) -> str:
    """The Markdown table of ``rows`` (default :data:`BENCH_TABLE`) from a ``bench.json``
    document: per figure the median over the runs and, for several runs, the range; a row the
    document's commit predates (:func:`measured_by`) says so."""
    rows = BENCH_TABLE if rows is None else rows
    figures = doc["figures"]
    n = doc.get("runs", 1)
    head = "median (range)" if n > 1 else "measured"
    lines = [
        f"| figure (`hrnav bench` key) | {head} | CPU-time ratio | target |",
        "|---|---|---|---|",
    ]
    for row in rows:
        if not measured_by(doc, row):
            lines.append(
                f"| {row.label} (`{row.key}`) | not measured: bench.json predates commit "
                f"{row.since} |  | {row.target or ''} |"
            )
            continue
        fig = figures.get(row.key)
        if fig is None:
            raise KeyError(f"bench.json has no figure {row.key!r} (a BENCH_TABLE row)")
        value = f"**{row.format(fig['median'])}**"
        if n > 1:
            value += f" ({row.format(fig['min'])}-{row.format(fig['max'])})"
        cpu = figures.get(row.key + "_cpu") if row.cpu else None
        cpu_cell = row.format(cpu["median"]) if cpu else ""
        target = ""
        if row.target:
            met = target_met(row.target, fig["median"])
            target = f"{row.target}: {'met' if met else '**missed**'}"
        lines.append(f"| {row.label} (`{row.key}`) | {value} | {cpu_cell} | {target} |")
    return "\n".join(lines)


def bench_header(context: Mapping) -> str:
    """The sentence above the benchmark table: which runs, commit, date, machine and load."""
    meta = context["bench_meta"]
    n = meta.get("runs", 1)
    loads = [x for run in meta.get("load_average", []) for x in run]
    load = f"load average {min(loads):.1f}-{max(loads):.1f}" if loads else "load not recorded"
    what = f"the median of {n} runs" if n > 1 else "one run"
    command = meta.get("command", "hrnav bench")
    commit, date = meta.get("commit", "unknown"), meta.get("date", "undated")
    machine = meta.get("machine", "an unrecorded machine")
    steals = [x for x in meta.get("steal_share", []) if x is not None]
    others = [x for x in meta.get("other_cpu_share", []) if x is not None]
    host = ""
    if others:
        host += f", other processes used {100 * max(others):.0f} % of the cores at most"
    if steals:
        host += f", the host took {100 * max(steals):.1f} % of their running time (steal)"
    sorts = [x for run in meta.get("host_sort_ms", []) for x in run]
    loops = [x for run in meta.get("host_loop_ms", []) for x in run]
    if sorts and loops:
        host += (
            f"; the host's speed, read before and after each run from two reference workloads "
            f"outside the project's code: a NumPy sort of a million floats took "
            f"{min(sorts):.1f}-{max(sorts):.1f} ms, a Python loop of a million additions "
            f"{min(loops):.0f}-{max(loops):.0f} ms"
        )
    text = (
        f"Generated from `docs/results/bench.json` ({what} of `{command}`, commit {commit}, "
        f"{date}) on {machine}, {load} during the runs{host}. Every ratio is against a "
        "baseline timed in the same run, interleaved with it; the CPU-time ratio is the same "
        "ratio in process CPU time, which other jobs on the machine disturb less."
    )
    spread = max(max(sorts) / min(sorts), max(loops) / min(loops)) if sorts and loops else 1.0
    if spread > SPEED_SPREAD_LIMIT:
        text += (
            f" **The host's speed changed during the runs** (a reference workload's time "
            f"ranged {spread:.1f}x): the absolute times spread with it, the per-tick ones most; "
            "the ratios timed within one run spread less."
        )
    cores = re.search(r"(\d+) cores", machine)
    if others:
        # measured directly: the load average also counts the benchmark's own threads
        busy = max(others) > OTHERS_LIMIT
    else:
        busy = bool(loads and cores and max(loads) > int(cores[1]))
    if busy:
        why = (
            f"other processes used more than {100 * OTHERS_LIMIT:.0f} % of the cores"
            if others
            else f"load average above its {cores[1]} cores"
        )
        text += (
            f" **Measured on a loaded machine** ({why}): "
            "other jobs shared the cores, so these figures are not final; re-measure them on "
            "an idle machine."
        )
    if steals and max(steals) > STEAL_LIMIT:
        text += (
            f" **Measured on a contended host** (more than {100 * STEAL_LIMIT:.0f} % of the "
            "running time stolen): every time in it is slower than the machine's own; "
            "re-measure them when the host is quiet."
        )
    return text


#: The other processes' share of the cores above which :func:`bench_header` flags a loaded
#: machine.
OTHERS_LIMIT = 0.1
#: The steal share above which :func:`bench_header` flags the figures as not the machine's own.
STEAL_LIMIT = 0.05
#: The ratio of the slowest to the fastest reading of a host-speed workload
#: (:func:`planner.app.bench_runs.host_speed`) above which :func:`bench_header` says the host's
#: speed changed during the runs (eight readings over a minute of the idle development machine
#: spread 1.28x and 1.30x: the host's own noise; its slow and fast hours differ 2-3x).
SPEED_SPREAD_LIMIT = 1.5


def _readme_bench(context: Mapping) -> str:
    return bench_header(context) + "\n\n" + bench_table(context["bench_json"])


# --- the README's evaluation and experiment tables -------------------------------------------


def _readme_benchmark_headline(context: Mapping) -> str:
    """The README's first table of the benchmark: every planner pooled over the scenes and
    modes, with the runs' count and the run's note (the machine, and whether it is complete)."""
    doc = context["benchmark_doc"]
    rows = doc["rows"]
    errors = sum(r.get("outcome") == "error" for r in rows)
    return (
        f"{len(rows)} runs ({errors} errors). {doc['run'].get('note', '')}\n\n"
        "Every planner over every scene and pedestrian mode (means ± 95 % t half-widths; "
        "n in brackets where a metric is defined for fewer runs):\n\n"
        + benchmark_report.headline_table(rows)
    )


def _readme_evaluation(context: Mapping) -> str:
    res = context["evaluation"]
    h = res["horizons_s"]
    rows = (
        ("SM paper", "SM, the paper's parameters (1.2 m/s, sigma2_lt = 0.5)"),
        ("SM calibrated", "SM calibrated on ETH"),
        ("GMR", "GMR (class-weighted)"),
        ("GMM", "GMM (combined)"),
        ("CV", "constant velocity (anchor)"),
    )
    lines = [
        "| model | " + " | ".join(f"{x:g} s" for x in h) + " |",
        "|---" * (len(h) + 1) + "|",
    ]
    for key, label in rows:
        label = evaluate.labelled(label, res["band_variance"].get(key))
        cells = [
            f"{100 * c:.1f} % / {w:.2f} m"
            for c, w in zip(res["band_coverage"][key], res["band_half_width"][key])
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def ethucy_table(res: Mapping) -> str:
    """The README's ETH/UCY table from ``docs/results/eth-ucy.json``: per model, ADE / FDE of
    the most likely path, the exact NLL (mean over the 12 steps) and the KDE NLL, averaged over
    the evaluated scenes and on Hotel, and a row of the published anchors."""
    scenes = res["scenes"]
    n = len(scenes)
    cols = [("avg", res["average"], "average" if n == 5 else f"average of {n} scenes")]
    if "hotel" in scenes:
        cols.append(("hotel", scenes["hotel"], "hotel"))
    unit = "ADE / FDE [m], NLL, KDE NLL [nats]"
    lines = [
        "| model | " + " | ".join(f"{label}: {unit}" for _, _, label in cols) + " |",
        "|---" * (len(cols) + 1) + "|",
    ]

    def cell(r, model):
        ade, fde = r["ade_fde"][model]
        nll = r["nll"].get(model)
        kde = r["kde_nll"].get(model)
        text = f"{ade:.2f} / {fde:.2f}, "
        text += "–" if nll is None else f"{sum(nll) / len(nll):.2f}"
        return text + ", " + ("–" if kde is None else f"{kde:.2f}")

    for model in ("SM", "GMR", "GMM", "CV", "linear"):
        lines.append(f"| {model} | " + " | ".join(cell(r, model) for _, r, _ in cols) + " |")
    a = res["anchors"]
    lin, tpp = a["linear (Social GAN paper)"], a["Trajectron++ most likely"]
    kde = a["Trajectron++ (dynamics integration) KDE NLL, nats"]
    pub = [
        f"linear {lin[key]}; Trajectron++ {tpp[key]}, KDE {kde[key]}"
        + ("" if key != "avg" or n == 5 else " (five scenes)")
        for key, _, _ in cols
    ]
    lines.append("| *published* | " + " | ".join(pub) + " |")
    return "\n".join(lines)


def _calibration_coverage(context: Mapping) -> str:
    """models.md's band table: the paper's and the calibrated SM on held-out Hotel."""
    res = context["evaluation"]
    h = res["horizons_s"]
    lines = [
        "| model | " + " | ".join(f"{x:g} s" for x in h) + " |",
        "|---" * (len(h) + 1) + "|",
    ]
    for key, label in (("SM paper", "paper SM"), ("SM calibrated", "calibrated SM")):
        cells = [
            f"{100 * c:.1f}% / {w:.2f} m"
            for c, w in zip(res["band_coverage"][key], res["band_half_width"][key])
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --- the rendered files ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Rendered:
    """A committed file generated (in whole or in parts) from ``sources``."""

    path: str  # relative to the repository root
    sources: tuple[str, ...]
    blocks: Mapping[str, Callable[[Mapping], str]] = dataclasses.field(default_factory=dict)
    whole: Callable[[Mapping], str] | None = None


RESULTS: list[Rendered] = [
    Rendered(
        "README.md",
        ("bench", "evaluation", "ethucy", "benchmark", "patrols"),
        {
            "patrols-summary": lambda c: patrols.summary(c["patrol_rows"]),
            "benchmark-headline": _readme_benchmark_headline,
            "benchmark-claims": lambda c: claims.markdown(c["claims"], c["beaten"]),
            "bench-table": _readme_bench,
            "evaluation-table": _readme_evaluation,
            "ethucy-table": lambda c: ethucy_table(c["ethucy"]),
        },
    ),
    Rendered("docs/engine.md", ("bench",)),  # inline values only
    Rendered("docs/simulation.md", ("bench",)),  # inline values only
    Rendered(
        "docs/models.md",
        ("evaluation", "summary"),
        {"calibration-coverage": _calibration_coverage},
    ),
    Rendered(
        "docs/results/evaluation.md",
        ("evaluation",),
        whole=lambda c: evaluate.to_markdown(c["evaluation"]),
    ),
    Rendered(
        "docs/results/reactive_ade.md",
        ("reactive_ade",),
        whole=lambda c: benchmark.ade_markdown(c["reactive_ade"]),
    ),
    Rendered(
        "docs/results/eth-ucy.md",
        ("ethucy",),
        whole=lambda c: ethucy_benchmark.to_markdown(c["ethucy"]),
    ),
    Rendered(
        "docs/results/soak.md",
        ("soak",),
        whole=lambda c: soak.markdown(c["soak"], c["soak"].get("note", "")),
    ),
    Rendered(
        "docs/rrtx.md",
        ("scaling",),
        {"scaling-table": lambda c: planner_bench.scaling_markdown(c["scaling"]).rstrip("\n")},
    ),
    Rendered(
        "docs/results/benchmark.md",
        ("benchmark",),
        whole=lambda c: benchmark_report.report(c["benchmark_doc"], c["benchmark_figures"]),
    ),
    Rendered(
        "docs/results/patrols.md",
        ("patrols",),
        whole=lambda c: patrols.markdown(c["patrol_rows"], PATROL_NOTE),
    ),
    Rendered(
        "docs/results/experiment.md",
        ("experiment", "experiment_gmm"),
        {
            "experiment-tables": lambda c: experiment.summary_tables(c["experiment_rows"]),
            "experiment-gmm-tables": lambda c: experiment.summary_tables(
                c["experiment_gmm_rows"], GMM_RERUN_COSTS
            ),
        },
    ),
]


def repository_root() -> Path:
    """The checkout this module lies in (``planner/app/`` two levels down), else the current
    folder."""
    here = Path(__file__).resolve().parents[2]
    return here if (here / "docs" / "results").is_dir() else Path.cwd()


def render(entry: Rendered, root: Path) -> str:
    """The text ``entry``'s file should have, rendered from its sources under ``root``."""
    context = load_context(root, entry.sources)
    if entry.whole is not None:
        return entry.whole(context)
    return render_text((Path(root) / entry.path).read_text(), context, entry.blocks)


def stale(root: Path, entries: Sequence[Rendered] | None = None) -> list[str]:
    """The files whose text differs from their rendering."""
    entries = RESULTS if entries is None else entries
    return [e.path for e in entries if render(e, root) != _text(Path(root) / e.path)]


def _text(path: Path) -> str | None:
    """The file's text, ``None`` when it does not exist yet (a new whole-file rendering)."""
    return path.read_text() if path.exists() else None


def update(root: Path, entries: Sequence[Rendered] | None = None) -> list[str]:
    """Re-render every file from its sources; returns the files that changed."""
    changed = []
    for e in RESULTS if entries is None else entries:
        path = Path(root) / e.path
        text = render(e, root)
        if text != _text(path):
            path.write_text(text)
            changed.append(e.path)
    return changed


def main(argv: Sequence[str] | None = None) -> int:
    """``hrnav results``: re-render the results files (``--check``: report, write nothing)."""
    p = argparse.ArgumentParser(prog="hrnav results", description=__doc__.split("\n")[0])
    p.add_argument("--check", action="store_true", help="only list the files that differ")
    p.add_argument("--root", default=None, help="repository root (default: this checkout)")
    args = p.parse_args(argv)
    root = Path(args.root) if args.root else repository_root()
    if args.check:
        bad = stale(root)
        for path in bad:
            print(f"{path}: differs from its rendering (run hrnav results)")
        return 1 if bad else 0
    for path in update(root):
        print(f"rendered {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
