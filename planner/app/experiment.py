"""The experiments of method §10: many crossings of BIWI Hotel, danger-aware versus length-only.

Scenario rule (seeded, documented in ``docs/simulation.md``). Pair ``i`` of seed ``s`` draws from
``numpy.random.default_rng([s, i])`` (adding pairs never changes earlier ones):

1. the robot crosses the sidewalk: it starts 0.6 m inside one long edge of the map (``x`` at
   the minimum or the maximum, side by a fair coin) and its goal is 0.6 m inside the other; the
   start's ``y`` is uniform over the map's length less 1.5 m at each end and the goal's ``y``
   within 3 m of it (a crossing, not a walk along the sidewalk); start and goal must be clear of
   the static obstacles;
2. the start time ``t0`` is uniform over the sequence (5 s from either end, room for the time
   limit), redrawn until some pedestrian comes within 1.5 m of the straight start-goal segment
   during the first 6 s (there is someone to avoid);
3. up to 500 draws; without a pedestrian near, the last draw clear of the obstacles is taken.

Every pair is run with each cost (``length``, ``danger-sm``, ``danger-gmr``, ``danger-gmm``) and
the same RRTX seed, so the comparisons are paired. Runs go pair by pair, with the slow
``danger-gmm`` runs after all the others; they go to a process pool (one JAX thread a
worker), one CSV row per finished run, flushed at once; a rerun skips rows already there.
The summary gives means with 95 % t intervals per cost and paired comparisons (mean difference
with its interval, paired t-test, Wilcoxon signed-rank) of every metric.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy import stats

from planner.app import figures as figs
from planner.app.jax_cache import setup_jax_cache
from planner.sim import scenes, simulation
from planner.sim.metrics import METRIC_NAMES

COST_LABELS = ("length", "danger-sm", "danger-gmr", "danger-gmm")
#: Every cost ``--costs`` accepts: the defaults and the GMM with the paper's line integral
#: (``danger-gmm`` is its conditional box index, on the SM/GMR scale).
COST_CHOICES = COST_LABELS + ("danger-gmm-line",)
SLOW_COSTS = ("danger-gmm", "danger-gmm-line")
N_PAIRS = 50
TIME_LIMIT = 10.0
N_INIT = 500
EDGE_MARGIN = 0.6
END_MARGIN = 1.5
GOAL_SPREAD = 3.0
NEAR = 1.5
LOOKAHEAD = 6.0
MAX_DRAWS = 500

CSV_FIELDS = (
    "pair",
    "cost",
    "seed",
    "start_x",
    "start_y",
    "goal_x",
    "goal_y",
    "t0",
    "outcome",
    "time_no_path",
    "grow_s",
    "wall_s",
    "error",
) + METRIC_NAMES


@dataclasses.dataclass(frozen=True)
class Scenario:
    pair: int
    start: tuple[float, float]
    goal: tuple[float, float]
    t0: float
    seed: int


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    s = np.clip(((p - a) @ d) / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * d), axis=1)


def _someone_near(scene, start: np.ndarray, goal: np.ndarray, t0: float) -> bool:
    """Whether a pedestrian comes within ``NEAR`` of the segment in ``[t0, t0 + LOOKAHEAD]``."""
    for tau in np.arange(0.0, LOOKAHEAD + 1e-9, 0.5):
        _, poses, _ = scene.crowd.state(t0 + tau)
        if len(poses) and _segment_distance(poses[:, :2], start, goal).min() < NEAR:
            return True
    return False


def draw_scenarios(scene, n_pairs: int = N_PAIRS, seed: int = 0, time_limit: float = TIME_LIMIT):
    """The scenario rule of the module docstring: ``n_pairs`` :class:`Scenario` for ``scene``."""
    x0, x1, y0, y1 = scene.bounds
    t_lo, t_hi = scene.crowd.t_first + 5.0, scene.crowd.t_last - time_limit - 5.0
    if t_hi <= t_lo:
        raise ValueError(
            f"time_limit {time_limit:g} s is too long for the {scene.name} sequence (5 s margins)"
        )
    out = []
    for i in range(n_pairs):
        rng = np.random.default_rng([seed, i])
        chosen = None
        for _ in range(MAX_DRAWS):
            left = rng.random() < 0.5
            xs, xg = (x0 + EDGE_MARGIN, x1 - EDGE_MARGIN)[:: 1 if left else -1]
            ys = rng.uniform(y0 + END_MARGIN, y1 - END_MARGIN)
            yg = float(np.clip(ys + rng.uniform(-GOAL_SPREAD, GOAL_SPREAD), y0 + 0.5, y1 - 0.5))
            t0 = float(np.round(rng.uniform(t_lo, t_hi), 1))
            start, goal = np.array([xs, ys]), np.array([xg, yg])
            if min(scene.static_clearance(start), scene.static_clearance(goal)) < 0.3:
                continue
            chosen = (start, goal, t0)
            if _someone_near(scene, start, goal, t0):
                break
        if chosen is None:
            raise ValueError(f"pair {i}: no start/goal clear of the obstacles in {MAX_DRAWS} draws")
        start, goal, t0 = chosen
        out.append(
            Scenario(
                pair=i,
                start=(round(float(start[0]), 3), round(float(start[1]), 3)),
                goal=(round(float(goal[0]), 3), round(float(goal[1]), 3)),
                t0=t0,
                seed=seed * 1000 + i,
            )
        )
    return out


# --- workers -----------------------------------------------------------------------------------

_SCENE = None
_DATA_DIR = None


def _worker_init(data_dir: str | None) -> None:
    """One JAX thread per worker, the persistent compile cache, the scene loaded once."""
    # JAX is imported by now, but XLA reads its flags when the backend starts (the first
    # computation), which comes after this initializer.
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "")
        + " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    )
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    global _DATA_DIR
    _DATA_DIR = data_dir
    setup_jax_cache()


def _scene():
    global _SCENE
    if _SCENE is None:
        _SCENE = scenes.biwi_hotel(_DATA_DIR)
    return _SCENE


def run_one(job: tuple[Scenario, str, float, int]) -> dict:
    """One run of the experiment: a CSV row (an ``error`` column instead of a crash)."""
    sc, cost, time_limit, n_init = job
    row = {
        "pair": sc.pair,
        "cost": cost,
        "seed": sc.seed,
        "start_x": sc.start[0],
        "start_y": sc.start[1],
        "goal_x": sc.goal[0],
        "goal_y": sc.goal[1],
        "t0": sc.t0,
        "error": "",
    }
    tic = time.perf_counter()
    try:
        kind, _, model = cost.partition("-")
        cfg = simulation.RunConfig(
            start=sc.start,
            goal=sc.goal,
            t0=sc.t0,
            time_limit=time_limit,
            cost="length" if kind == "length" else "danger",
            model=model or "sm",
            seed=sc.seed,
            n_init=n_init,
        )
        result = simulation.simulate(_scene(), cfg)
        row.update(result.metrics)
        row.update(outcome=result.outcome, time_no_path=result.time_no_path, grow_s=result.grow_s)
    except Exception as e:  # a failed run is a row, so the experiment goes on
        row.update(outcome="error", error=f"{type(e).__name__}: {e}".splitlines()[0][:300])
    row["wall_s"] = time.perf_counter() - tic
    return row


def read_results(path: Path) -> list[dict]:
    """Rows of a results CSV as dicts of floats / bools / strings (empty cells are None)."""
    if not path.exists():
        return []
    rows = []
    with open(path, newline="") as f:
        for raw in csv.DictReader(f):
            row: dict = {}
            for k, v in raw.items():
                if v is None or v == "":
                    row[k] = None
                elif k in ("cost", "outcome", "error"):
                    row[k] = v
                elif v in ("True", "False"):
                    row[k] = v == "True"
                else:
                    try:
                        row[k] = float(v)
                    except ValueError:
                        row[k] = v
            rows.append(row)
    return rows


def run_experiment(
    data_dir: str | None,
    out_dir: Path,
    docs_dir: Path | None = Path("docs"),
    n_pairs: int = N_PAIRS,
    seed: int = 0,
    costs: Sequence[str] = COST_LABELS,
    time_limit: float = TIME_LIMIT,
    n_init: int = N_INIT,
    workers: int | None = None,
    figures: bool = True,
) -> list[dict]:
    """Runs (or resumes) the experiment and writes ``results.csv``, ``summary.md`` and figures.

    Returns the rows of ``results.csv`` for the chosen costs.
    """
    scene = scenes.biwi_hotel(data_dir)  # fails early, in one line, on a bad data_dir
    data_dir = str(scenes.resolve_data_dir(data_dir))
    for cost in costs:
        if cost.startswith("danger-") and cost != "danger-sm":
            simulation.load_danger_model(cost.split("-", 1)[1])  # fitted models must exist
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenarios = draw_scenarios(scene, n_pairs, seed, time_limit)
    results_csv = out_dir / "results.csv"
    done = {(int(r["pair"]), r["cost"]) for r in read_results(results_csv) if r["outcome"]}
    # Pair by pair, but the GMM cost (by far the slowest danger engine) after all the others:
    # an experiment cut short still has every pair for length, SM and GMR, and GMM for the
    # first pairs.
    jobs = [
        (sc, cost, time_limit, n_init)
        for slow in (False, True)
        for sc in scenarios
        for cost in costs
        if (cost in SLOW_COSTS) == slow and (sc.pair, cost) not in done
    ]
    n_workers = workers or os.cpu_count() or 1
    total = len(scenarios) * len(costs)
    print(
        f"experiment: {total} runs ({len(done)} already in {results_csv}), "
        f"{len(jobs)} to go on {n_workers} workers",
        file=sys.stderr,
        flush=True,
    )
    new_file = not results_csv.exists()
    with open(results_csv, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        if new_file:
            writer.writeheader()
            f.flush()
        if jobs:
            tic = time.perf_counter()
            ctx = mp.get_context("spawn")  # JAX does not survive fork
            with ctx.Pool(n_workers, initializer=_worker_init, initargs=(data_dir,)) as pool:
                for k, row in enumerate(pool.imap_unordered(run_one, jobs), start=1):
                    writer.writerow(row)
                    f.flush()
                    rate = (time.perf_counter() - tic) / k
                    print(
                        f"experiment: {k + len(done)}/{total} pair {row['pair']} {row['cost']}: "
                        f"{row['outcome']}, ETA {rate * (len(jobs) - k) / 60:.1f} min",
                        file=sys.stderr,
                        flush=True,
                    )
    rows = [r for r in read_results(results_csv) if r["cost"] in costs]
    summary = summarize(rows, costs)
    (out_dir / "summary.md").write_text(summary)
    if docs_dir is not None and figures:
        figs.experiment_figures(scene, rows, Path(docs_dir) / "figures", n_init=n_init)
    print(f"experiment: wrote {results_csv} and {out_dir / 'summary.md'}", file=sys.stderr)
    return rows


# --- statistics --------------------------------------------------------------------------------

# every method §10 metric is summarised, in the order of metrics.json
SUMMARY_METRICS = METRIC_NAMES
COMPARISONS = (
    ("danger-sm", "length"),
    ("danger-gmr", "length"),
    ("danger-gmm", "length"),
    ("danger-gmr", "danger-sm"),
    ("danger-gmm", "danger-sm"),
    ("danger-gmm", "danger-gmr"),
    ("danger-gmm-line", "length"),
    ("danger-gmm", "danger-gmm-line"),
)


def metric_value(row: dict, metric: str) -> float:
    """``row[metric]`` as a float, NaN where the run does not define it (missing, ``None`` or
    an empty CSV cell)."""
    v = row.get(metric)
    if v is None or v == "":
        return math.nan
    return float(v)


def mean_ci(x: np.ndarray, level: float = 0.95) -> tuple[float, float, int]:
    """Mean and half-width of the two-sided Student-t interval of the finite values of ``x``."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return math.nan, math.nan, 0
    if n == 1:
        return float(x[0]), math.nan, 1
    half = stats.t.ppf(0.5 + level / 2, n - 1) * x.std(ddof=1) / math.sqrt(n)
    return float(x.mean()), float(half), n


def paired(a: np.ndarray, b: np.ndarray) -> dict:
    """Paired comparison of ``a - b`` over the pairs where both are finite.

    Returns the mean difference and its 95 % t interval half-width, the paired t-test p-value
    and the Wilcoxon signed-rank p-value (``nan`` when every difference is 0 or n < 2). A
    difference that is the same in every pair, to the rounding of the values (its spread
    within 1e-12 of their magnitude), has t-test p-value 0: the limit of the test, which SciPy
    would compute from rounding noise (and warn of the cancellation).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b)
    d = a[ok] - b[ok]
    mean, half, n = mean_ci(d)
    p_t = p_w = math.nan
    if n >= 2 and np.any(d != 0):
        scale = max(float(np.abs(a[ok]).max()), float(np.abs(b[ok]).max()))
        constant = d.max() - d.min() <= 1e-12 * scale
        p_t = 0.0 if constant else float(stats.ttest_rel(a[ok], b[ok]).pvalue)
        p_w = float(stats.wilcoxon(d).pvalue)
    return {"mean": mean, "half": half, "n": n, "p_t": p_t, "p_wilcoxon": p_w}


def _by_cost(rows: list[dict], costs: Sequence[str]) -> tuple[list[int], dict]:
    pairs = sorted({int(r["pair"]) for r in rows})
    index = {p: k for k, p in enumerate(pairs)}
    table = {}
    for cost in costs:
        m = {name: np.full(len(pairs), np.nan) for name in SUMMARY_METRICS}
        for r in rows:
            if r["cost"] != cost or r.get("outcome") in (None, "error"):
                continue
            for name in SUMMARY_METRICS:
                m[name][index[int(r["pair"])]] = metric_value(r, name)
        table[cost] = m
    return pairs, table


def same_paths(table: dict, a: str, b: str) -> tuple[int, int]:
    """Pairs where costs ``a`` and ``b`` drove the same path: equal path length and closest
    approach to 1 mm (a comparison of such pairs says nothing about the costs); and the pairs
    where both runs define them."""
    pa, pb = table[a]["path_length"], table[b]["path_length"]
    ca, cb = table[a]["min_clearance_center"], table[b]["min_clearance_center"]
    both = np.isfinite(pa) & np.isfinite(pb) & np.isfinite(ca) & np.isfinite(cb)
    same = both & (np.abs(pa - pb) < 1e-3) & (np.abs(ca - cb) < 1e-3)
    return int(same.sum()), int(both.sum())


def fmt_ci(x: float, half: float = math.nan, digits: int | None = None) -> str:
    """``x ± half`` as the tables print it (``–`` for NaN; ``digits`` decimals, by default 3
    below 100 and 1 above)."""
    if not math.isfinite(x):
        return "–"
    if digits is None:
        digits = 3 if abs(x) < 100 else 1
    if math.isfinite(half):
        return f"{x:.{digits}f} ± {half:.{digits}f}"
    return f"{x:.{digits}f}"


def p_text(p: float) -> str:
    """A p-value as the tables print it (``–`` for NaN, ``<1e-4`` below that)."""
    if not math.isfinite(p):
        return "–"
    return f"{p:.2g}" if p >= 1e-4 else "<1e-4"


def statistics(rows: list[dict], costs: Sequence[str] = COST_LABELS) -> dict:
    """The numbers :func:`summary_tables` prints, as nested dicts (the context in which
    ``docs/results/experiment.md`` and the README quote them, :mod:`planner.app.results`).

    Returns:
      ``pairs`` (the number of pairs), ``runs``, ``errors``; ``mean``, ``half`` (95 % interval
      half-width) and ``n`` as ``[cost][metric]``; ``runs_with`` ``[cost][metric]``: the runs
      where the metric is > 0; ``paired`` ``["A - B"][metric]``: :func:`paired`'s dict;
      ``same_paths`` ``["A - B"]``: :func:`same_paths`'s count of identical paths.
    """
    pairs, table = _by_cost(rows, costs)
    out: dict = {
        "pairs": len(pairs),
        "runs": len(rows),
        "errors": sum(r.get("outcome") == "error" for r in rows),
        "mean": {},
        "half": {},
        "n": {},
        "runs_with": {},
        "paired": {},
        "same_paths": {},
    }
    for cost in costs:
        stats_ = {name: mean_ci(table[cost][name]) for name in SUMMARY_METRICS}
        out["mean"][cost] = {k: v[0] for k, v in stats_.items()}
        out["half"][cost] = {k: v[1] for k, v in stats_.items()}
        out["n"][cost] = {k: v[2] for k, v in stats_.items()}
        out["runs_with"][cost] = {
            k: int(np.sum(np.nan_to_num(v, nan=0.0) > 0)) for k, v in table[cost].items()
        }
    for a, b in COMPARISONS:
        if a in costs and b in costs:
            out["paired"][f"{a} - {b}"] = {
                name: paired(table[a][name], table[b][name]) for name in SUMMARY_METRICS
            }
            out["same_paths"][f"{a} - {b}"] = same_paths(table, a, b)[0]
    return out


def summarize(rows: list[dict], costs: Sequence[str] = COST_LABELS) -> str:
    """The Markdown summary: per-cost means with 95 % intervals, then paired comparisons."""
    return "# Experiment summary\n\n" + summary_tables(rows, costs)


def summary_tables(rows: list[dict], costs: Sequence[str] = COST_LABELS) -> str:
    """:func:`summarize` without its title: the tables that ``docs/results/experiment.md``
    carries, rendered from ``docs/results/experiment.csv``."""
    pairs, table = _by_cost(rows, costs)
    errors = [r for r in rows if r.get("outcome") == "error"]
    lines = [
        f"{len(pairs)} start/goal pairs x {len(costs)} costs ({len(rows)} runs, "
        f"{len(errors)} errors). Means ± 95 % t-interval half-width over the runs where the "
        "metric is defined (n in brackets where fewer than all).",
        "",
        "| metric | " + " | ".join(costs) + " |",
        "| --- | " + " | ".join("---" for _ in costs) + " |",
    ]
    for name in SUMMARY_METRICS:
        cells = []
        for cost in costs:
            mean, half, n = mean_ci(table[cost][name])
            cell = fmt_ci(mean, half)
            if 0 < n < len(pairs):
                cell += f" [{n}]"
            cells.append(cell)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Runs that stopped at least once (time_not_moving > 0) and runs with a side switch:",
        "",
        "| cost | stopped | side switches > 0 | collisions > 0 | success |",
        "| --- | --- | --- | --- | --- |",
    ]
    for cost in costs:
        m = table[cost]
        ok = np.isfinite(m["time_not_moving"])
        n = int(ok.sum())

        def frac(x, ok=ok, n=n):
            return f"{int(np.sum(x[ok] > 0))}/{n}"

        lines.append(
            f"| {cost} | {frac(m['time_not_moving'])} | {frac(m['side_switches'])} | "
            f"{frac(m['collisions'])} | {frac(m['success'])} |"
        )
    lines += [
        "",
        "## Paired comparisons",
        "",
        "Mean of (A - B) over pairs where both runs define the metric, ± 95 % t-interval, with the "
        "paired t-test and Wilcoxon signed-rank p-values (two-sided).",
        "",
    ]
    for a, b in COMPARISONS:
        if a not in costs or b not in costs:
            continue
        same, both = same_paths(table, a, b)
        lines += [
            f"### {a} - {b}",
            "",
            f"The same path (length and closest approach equal to 1 mm) in {same} of {both} pairs.",
            "",
            "| metric | mean difference | n | p (t) | p (Wilcoxon) |",
            "| --- | --- | --- | --- | --- |",
        ]
        for name in SUMMARY_METRICS:
            r = paired(table[a][name], table[b][name])
            lines.append(
                f"| {name} | {fmt_ci(r['mean'], r['half'])} | {r['n']} | {p_text(r['p_t'])} | "
                f"{p_text(r['p_wilcoxon'])} |"
            )
        lines.append("")
    if errors:
        lines += ["## Errors", ""]
        lines += [f"- pair {int(r['pair'])} {r['cost']}: {r['error']}" for r in errors[:20]]
        lines.append("")
    return "\n".join(lines) + "\n"
