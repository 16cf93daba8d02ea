"""``docs/results/benchmark.md``: the social-navigation benchmark's report, from its files alone.

A committed benchmark is a folder (``docs/results/benchmark/``) holding what ``hrnav benchmark``
wrote there (``results.csv``, ``summary.md``, ``figures/``, ``trajectories/``) and ``run.json``:
the commands that filled it, in order, and a note on the machine and its load. :func:`report`
renders the whole report from these two files: the commands and the note, the paper's claims
judged by the fixed rules of :mod:`planner.app.claims`, what the danger cost costs against the
length-only cost, the 10 Hz budget per planner, where another planner beats the danger-aware
RRTX, then :func:`planner.app.benchmark.summarize`'s tables.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Sequence
from pathlib import Path

from planner.app import benchmark, claims
from planner.app.experiment import fmt_ci, mean_ci, metric_value, p_text

__all__ = ["load", "report", "danger_cost_table", "budget_table", "headline_table", "HEADLINE"]

#: The metrics of the README's table, pooled over every scene and mode, with their headings.
HEADLINE = (
    ("success", "success"),
    ("collisions_robot_on_person", "robot-on-person contacts / run"),
    ("collisions_person_on_robot", "person-on-robot contacts / run"),
    ("min_distance", "min distance m"),
    ("personal_intrusions", "personal-space share"),
    ("time_to_goal", "time to goal s"),
    ("time_not_moving", "time not moving s"),
    ("side_switches", "side switches / run"),
)


def load(folder: str | Path) -> dict:
    """``{"rows": results.csv's rows, "run": run.json}`` of a benchmark folder."""
    folder = Path(folder)
    return {
        "rows": benchmark.read_results(folder / "results.csv"),
        "run": json.loads((folder / "run.json").read_text()),
    }


def _rate(rows: Sequence[dict], key: str) -> tuple[int, int]:
    return sum(bool(r.get(key)) for r in rows), len(rows)


def _ok(rows: Sequence[dict]) -> list[dict]:
    return [r for r in rows if r.get("outcome") not in (None, "", "error")]


def danger_cost_table(rows: Sequence[dict]) -> str:
    """Per scene and pedestrian mode: success of ``rrtx-length`` and ``rrtx-sm`` over the same
    units, and the paired difference of their time to goal where both arrived."""
    table = claims.units_table(rows)
    lines = [
        "| scene | pedestrians | success, length-only | success, SM | time to goal, length-only "
        "s | SM minus length-only s (both arrived) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for cell in sorted(table, key=lambda c: (benchmark.SCENES + ("sidewalk",)).index(c[0])):
        runs = table[cell]
        a, b = runs.get(claims.LENGTH, {}), runs.get(claims.REFERENCE, {})
        units = sorted(set(a) & set(b))
        if not units:
            continue
        sa = sum(bool(a[u].get("success")) for u in units)
        sb = sum(bool(b[u].get("success")) for u in units)
        r = claims.compare(table, [cell], claims.REFERENCE, claims.LENGTH, "time_to_goal")
        mean_len, half_len, _ = mean_ci([metric_value(a[u], "time_to_goal") for u in units])
        lines.append(
            f"| {cell[0]} | {cell[1]} | {sa} / {len(units)} | {sb} / {len(units)} | "
            f"{fmt_ci(mean_len, half_len, digits=2)} | "
            f"{fmt_ci(r['mean'], r['half'], digits=2)} (n = {r['n']}, p = {p_text(r['p_t'])}) |"
        )
    return "\n".join(lines) + "\n"


def budget_table(rows: Sequence[dict]) -> str:
    """Per planner: runs, the runs with a planning call longer than one tick (0.1 s), such
    calls in all, and the median and the largest of the runs' tick p95."""
    ok = _ok(rows)
    planners = [
        p for p in benchmark.planners_mod.PLANNER_NAMES if any(r["planner"] == p for r in ok)
    ]
    lines = [
        "| planner | runs | runs with a late tick | late ticks | tick p95 ms, median of runs | "
        "largest tick p95 ms |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for p in planners:
        rs = [r for r in ok if r["planner"] == p]
        late = [metric_value(r, "ticks_late") for r in rs]
        late = [int(v) for v in late if math.isfinite(v)]
        p95 = sorted(v for v in (metric_value(r, "tick_ms_p95") for r in rs) if math.isfinite(v))
        med = statistics.median(p95) if p95 else math.nan
        top = p95[-1] if p95 else math.nan
        lines.append(
            f"| {p} | {len(rs)} | {sum(v > 0 for v in late)} | {sum(late)} | "
            f"{fmt_ci(med, digits=2)} | {fmt_ci(top, digits=2)} |"
        )
    return "\n".join(lines) + "\n"


def headline_table(rows: Sequence[dict]) -> str:
    """Per planner (``rrtx-sm`` first), the :data:`HEADLINE` metrics' means ± 95 % t
    half-widths over every finished run of every scene and mode, and the runs with a late
    tick."""
    ok = _ok(rows)
    names = benchmark.planners_mod.PLANNER_NAMES
    planners = [p for p in names if any(r["planner"] == p for r in ok)]
    planners = [claims.REFERENCE] * (claims.REFERENCE in planners) + [
        p for p in planners if p != claims.REFERENCE
    ]
    lines = [
        "| planner | runs | " + " | ".join(h for _, h in HEADLINE) + " | runs with a late tick |",
        "| --- | --- | " + " | ".join("---" for _ in HEADLINE) + " | --- |",
    ]
    for p in planners:
        rs = [r for r in ok if r["planner"] == p]
        cells = []
        for key, _ in HEADLINE:
            mean, half, n = mean_ci([metric_value(r, key) for r in rs])
            cells.append(fmt_ci(mean, half, digits=2) + (f" [{n}]" if 0 < n < len(rs) else ""))
        late = sum(metric_value(r, "ticks_late") > 0 for r in rs)
        lines.append(f"| {p} | {len(rs)} | " + " | ".join(cells) + f" | {late} |")
    return "\n".join(lines) + "\n"


def _demote(text: str) -> str:
    """Every Markdown heading of ``text`` one level down (``#`` -> ``##``)."""
    return "\n".join("#" + line if line.startswith("#") else line for line in text.splitlines())


def report(doc: dict, figures: dict | None = None) -> str:
    """The whole of ``docs/results/benchmark.md`` (module docstring) from :func:`load`'s
    document; ``figures``: what ``hrnav figures --benchmark`` drew
    (``figures.json``), said under the claims."""
    rows, run = doc["rows"], doc["run"]
    judged = claims.judge(rows)
    beaten = claims.beaten(rows)
    ok = _ok(rows)
    lines = [
        "# The social-navigation benchmark: the paper's claims and the baselines",
        "",
        "Rendered by `hrnav results` from `docs/results/benchmark/results.csv` (one row a run) "
        "and `docs/results/benchmark/run.json` (the commands and the machine). The commands, "
        "in order, into one folder (a resumed or extended benchmark skips the runs it holds):",
        "",
        "```bash",
        *run["commands"],
        "```",
        "",
        run.get("note", ""),
        "",
        f"{len(rows)} runs, {len(rows) - len(ok)} of them errors.",
        "",
        "## The paper's claims",
        "",
        "Judged by the fixed rules of `planner/app/claims.py` (written before these runs): "
        "a unit is one scene, pedestrian mode, start/goal pair and seed; *pooled* is every "
        "unit of every scene and mode, a *cell* one scene and mode; a difference counts at "
        "paired t p < 0.05. Supported: pooled for the claim and no cell against; not supported: "
        "pooled against, or neither pooled nor any cell for; mixed otherwise. Between the "
        "models: the SM against the GMR and the GMM on "
        f"{len(claims.MODEL_METRICS)} metrics ({', '.join(claims.MODEL_METRICS)}), Holm-"
        "adjusted; supported when none differs, not supported when half or more do.",
        "",
        claims.markdown(judged, beaten),
        "Per cell, the claims' paired differences (SM minus length-only; p of the paired t-test):",
        "",
        "| cell | " + " | ".join(f"`{c.metric}`" for c in claims.CLAIMS) + " |",
        "| --- | " + " | ".join("---" for _ in claims.CLAIMS) + " |",
    ]
    for cell in judged["cells"]:
        cells = []
        for c in claims.CLAIMS:
            r = judged[c.key]["cells"][cell]
            cells.append(
                f"{r['mean']:+.3f} (p {p_text(r['p_t'])}, n {r['n']})"
                if r["n"] and math.isfinite(r["mean"])
                else "–"
            )
        lines.append(f"| {cell} | " + " | ".join(cells) + " |")
    if figures:
        same = figures["same_trajectory_as_benchmark"]
        lines += [
            "",
            f"Fig. 2b and Fig. 3 (`docs/figures/fig2b.png`, `fig3.png`) re-run the unit where "
            f"the length-only robot, arriving, came closest to a person: {figures['scene']} "
            f"{figures['pedestrians']}, pair {figures['pair']}, seed {figures['seed']} (t0 = "
            f"{figures['t0']:g} s), at the benchmark's settings. The re-runs drove the "
            "benchmark's trajectory: "
            + ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in same.items())
            + " (with a measured latency a re-run's timing may differ).",
        ]
    lines += [
        "",
        "## What the danger cost costs",
        "",
        "Success and time to goal of the danger-aware RRTX (SM) against the length-only RRTX "
        "on the same units:",
        "",
        danger_cost_table(rows),
        "## The 10 Hz budget",
        "",
        "A planning call longer than one tick (0.1 s) is late; with `--latency measured` the "
        "robot drives its previous plan until the call returns.",
        "",
        budget_table(rows),
        _demote(benchmark.summarize(rows)),
        "",
    ]
    return "\n".join(lines)
