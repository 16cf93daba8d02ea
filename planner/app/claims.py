"""The paper's four claims judged on the social-navigation benchmark's results, by fixed rules.

The rules were written before the definitive benchmark ran, and :func:`judge` applies them to
the rows of ``hrnav benchmark``'s ``results.csv`` (:func:`planner.app.benchmark.read_results`)
alone. A *unit* is one ``(scene, pedestrians, pair, seed)``: the same start, goal, start time and
planner seed for every planner, so every comparison is paired. Rows that ended in an error are
left out; a metric a run does not define (``time_to_goal`` of a run that did not arrive) leaves
that unit out of that metric's comparison.

The three comparative claims compare the danger-aware RRTX with the SM (``rrtx-sm``) against the
length-only RRTX (``rrtx-length``) on one metric each (:data:`CLAIMS`), the paired difference
over every unit of every scene and pedestrian mode together (*pooled*) and in each scene and
mode on its own (a *cell*). A difference *favours* the claim when its sign is the claimed one
and its paired t-test gives p < 0.05; it *goes against* it when its sign is the other and p <
0.05. The verdict:

- **supported**: the pooled difference favours the claim and no cell goes against it;
- **not supported**: the pooled difference goes against the claim, or neither the pooled
  difference nor any cell favours it;
- **mixed**: anything else (the pooled difference favours it but a cell goes against it, or only
  some cells favour it).

The fourth claim, no significant difference between the motion models, is a claim of no
effect: the SM against the GMR and against the GMM (``rrtx-gmr``, ``rrtx-gmm``), each on every
metric of :data:`MODEL_METRICS`, pooled, with the p-values of the paired t-tests adjusted for
the number of comparisons (Holm). **supported** when no adjusted p is below 0.05, **not
supported** when at least half of the comparisons are, **mixed** otherwise. Beside it goes the
share of units where the two planners drove the identical trajectory: where most trajectories
are identical, "no difference" says more about the graph than about the models.

:func:`beaten` lists, for every planner and metric of :data:`DIRECTION`, where a planner is
better than ``rrtx-sm`` with p < 0.05 pooled: what the README says on its first screen of
results.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from planner.app.experiment import metric_value, p_text, paired

__all__ = [
    "CLAIMS",
    "Claim",
    "DIRECTION",
    "MODEL_METRICS",
    "ALPHA",
    "beaten",
    "holm",
    "judge",
    "markdown",
    "units_table",
    "verdict",
]

ALPHA = 0.05
REFERENCE = "rrtx-sm"
LENGTH = "rrtx-length"


@dataclasses.dataclass(frozen=True)
class Claim:
    """A comparative claim: ``planner`` is better than ``against`` on ``metric``, where better
    is lower for ``better = -1`` and higher for ``better = +1``."""

    key: str
    text: str
    metric: str
    better: int
    planner: str = REFERENCE
    against: str = LENGTH


#: The paper's comparative claims, each on the metric that measures it (docs/simulation.md).
CLAIMS = (
    Claim("continuous", "continuous motion, no stopping", "time_not_moving", -1),
    Claim("jitter", "no jitter between homotopy classes", "side_switches", -1),
    Claim("clearance", "larger clearance", "min_distance", +1),
)
#: The models compared with the SM in the claim of no difference between models.
MODELS = ("rrtx-gmr", "rrtx-gmm")
#: The metrics on which the models are compared.
MODEL_METRICS = (
    "success",
    "collisions",
    "min_distance",
    "time_to_goal",
    "personal_intrusions",
    "time_not_moving",
    "side_switches",
)
#: Which way each metric is better: +1 higher, -1 lower.
DIRECTION = {
    "success": +1,
    "collisions_robot_on_person": -1,
    "collisions_person_on_robot": -1,
    "timeout": -1,
    "time_to_goal": -1,
    "path_length_ratio": -1,
    "path_irregularity": -1,
    "min_distance": +1,
    "intimate_intrusions": -1,
    "personal_intrusions": -1,
    "danger_frequency": -1,
    "jerk": -1,
    "time_not_moving": -1,
}


def units_table(rows: Sequence[dict]) -> dict:
    """``{(scene, pedestrians): {planner: {unit: row}}}`` of the finished rows (unit ``(pair,
    seed)``)."""
    out: dict = {}
    for r in rows:
        if r.get("outcome") in (None, "", "error"):
            continue
        cell = out.setdefault((r["scene"], r["pedestrians"]), {})
        cell.setdefault(r["planner"], {})[(int(r["pair"]), int(r["seed"]))] = r
    return out


def _arrays(table: dict, cells, a: str, b: str, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """The metric of ``a`` and of ``b`` over the units of ``cells`` both ran."""
    xa, xb = [], []
    for cell in cells:
        runs = table.get(cell, {})
        ra, rb = runs.get(a, {}), runs.get(b, {})
        for u in sorted(set(ra) & set(rb)):
            xa.append(metric_value(ra[u], metric))
            xb.append(metric_value(rb[u], metric))
    return np.asarray(xa, float), np.asarray(xb, float)


def compare(table: dict, cells, a: str, b: str, metric: str) -> dict:
    """:func:`planner.app.experiment.paired` of ``a - b`` on ``metric`` over ``cells``, with the
    means of both."""
    xa, xb = _arrays(table, cells, a, b, metric)
    out = paired(xa, xb)
    ok = np.isfinite(xa) & np.isfinite(xb)
    out["mean_a"] = float(xa[ok].mean()) if ok.any() else math.nan
    out["mean_b"] = float(xb[ok].mean()) if ok.any() else math.nan
    return out


def _side(r: dict, better: int) -> int:
    """+1 when ``r`` favours the claim, -1 when it goes against it, 0 otherwise."""
    p = r["p_t"]
    if not (math.isfinite(p) and p < ALPHA and math.isfinite(r["mean"]) and r["mean"] != 0):
        return 0
    return 1 if r["mean"] * better > 0 else -1


def verdict(pooled_side: int, cell_sides: Sequence[int]) -> str:
    """The verdict of a comparative claim (module docstring) from the sides of its pooled
    difference and of its cells (+1 favours, -1 goes against, 0 neither)."""
    if pooled_side > 0 and not any(s < 0 for s in cell_sides):
        return "supported"
    if pooled_side < 0 or (pooled_side == 0 and not any(s > 0 for s in cell_sides)):
        return "not supported"
    return "mixed"


def holm(p: Sequence[float]) -> list[float]:
    """Holm's step-down adjustment of the p-values ``p`` (NaN stays NaN, and does not count)."""
    p = [float(x) for x in p]
    idx = [i for i, x in enumerate(p) if math.isfinite(x)]
    order = sorted(idx, key=lambda i: p[i])
    m = len(order)
    out = [math.nan] * len(p)
    running = 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p[i]))
        out[i] = running
    return out


def _identical(table: dict, cells, a: str, b: str) -> tuple[int, int]:
    same = both = 0
    for cell in cells:
        runs = table.get(cell, {})
        ra, rb = runs.get(a, {}), runs.get(b, {})
        for u in set(ra) & set(rb):
            sa, sb = ra[u].get("trajectory_sha"), rb[u].get("trajectory_sha")
            if sa and sb:
                both += 1
                same += sa == sb
    return same, both


def judge(rows: Sequence[dict]) -> dict:
    """Every claim's verdict and the numbers behind it (module docstring), as nested dicts:
    ``{key: {"verdict", "text", "metric", "pooled", "cells", ...}, "models": {...}}``."""
    table = units_table(rows)
    cells = sorted(table)
    out: dict = {"cells": [f"{s}/{m}" for s, m in cells]}
    for c in CLAIMS:
        pooled = compare(table, cells, c.planner, c.against, c.metric)
        per_cell = {f"{s}/{m}": compare(table, [(s, m)], c.planner, c.against, c.metric)
                    for s, m in cells}  # fmt: skip
        sides = [_side(r, c.better) for r in per_cell.values() if r["n"] > 0]
        out[c.key] = {
            "text": c.text,
            "metric": c.metric,
            "planner": c.planner,
            "against": c.against,
            "pooled": pooled,
            "cells": per_cell,
            "cells_for": sum(s > 0 for s in sides),
            "cells_against": sum(s < 0 for s in sides),
            "cells_n": len(sides),
            "verdict": verdict(_side(pooled, c.better), sides) if pooled["n"] else "no data",
        }
    comparisons = [(m, metric) for m in MODELS for metric in MODEL_METRICS]
    results = [compare(table, cells, m, REFERENCE, metric) for m, metric in comparisons]
    adjusted = holm([r["p_t"] for r in results])
    per = {}
    for (m, metric), r, p in zip(comparisons, results, adjusted):
        r = dict(r, p_holm=p)
        per.setdefault(m, {})[metric] = r
    tested = [p for p, r in zip(adjusted, results) if r["n"] > 0]
    n_sig = sum(math.isfinite(p) and p < ALPHA for p in tested)
    if not tested:
        models_verdict = "no data"
    elif n_sig == 0:
        models_verdict = "supported"
    elif 2 * n_sig >= len(tested):
        models_verdict = "not supported"
    else:
        models_verdict = "mixed"
    out["models"] = {
        "text": "no significant difference between models",
        "verdict": models_verdict,
        "comparisons": per,
        "significant": n_sig,
        "tested": len(tested),
        "identical": {
            m: dict(zip(("same", "both"), _identical(table, cells, m, REFERENCE))) for m in MODELS
        },  # fmt: skip
        "significant_list": [
            f"{m} {metric}"
            for (m, metric), p in zip(comparisons, adjusted)
            if math.isfinite(p) and p < ALPHA
        ],
    }
    return out


def beaten(rows: Sequence[dict], reference: str = REFERENCE) -> list[dict]:
    """Every ``(planner, metric)`` of :data:`DIRECTION` where ``planner`` is better than
    ``reference`` pooled over every scene and mode with paired p < 0.05: its means and p."""
    table = units_table(rows)
    cells = sorted(table)
    planners = sorted({p for runs in table.values() for p in runs} - {reference})
    out = []
    for p in planners:
        for metric, better in DIRECTION.items():
            r = compare(table, cells, p, reference, metric)
            if _side(r, better) > 0:
                out.append({"planner": p, "metric": metric, **r})
    return out


def _num(x: float, digits: int = 3) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}f}"


def markdown(judged: dict, beaten_rows: Sequence[dict] = ()) -> str:
    """The claims' table (one row a claim: verdict and the numbers behind it), and the list of
    where a planner beats ``rrtx-sm``."""
    lines = [
        "| paper's claim | verdict | what the numbers say |",
        "| --- | --- | --- |",
    ]
    for c in CLAIMS:
        j = judged[c.key]
        r = j["pooled"]
        lines.append(
            f"| {j['text']} | **{j['verdict']}** | `{j['metric']}` {j['against']} "
            f"{_num(r['mean_b'])} -> {j['planner']} {_num(r['mean_a'])}, difference "
            f"{_num(r['mean'])} ± {_num(r['half'])} (n = {r['n']}, paired t p = "
            f"{p_text(r['p_t'])}); "
            f"in {j['cells_for']} of {j['cells_n']} scene/mode cells for the claim, "
            f"{j['cells_against']} against |"
        )
    m = judged["models"]
    ident = "; ".join(
        f"{k} = rrtx-sm on {v['same']} of {v['both']} units" for k, v in m["identical"].items()
    )
    sig = ", ".join(m["significant_list"]) or "none"
    lines.append(
        f"| {m['text']} | **{m['verdict']}** | {m['significant']} of {m['tested']} comparisons "
        f"(GMR and GMM against the SM on {len(MODEL_METRICS)} metrics) differ after Holm's "
        f"adjustment: {sig}. Identical trajectories: {ident} |"
    )
    lines.append("")
    if beaten_rows:
        lines += [
            "Where another planner beats `rrtx-sm` (pooled over every scene and mode, paired "
            "t p < 0.05; its mean, then the SM's):",
            "",
        ]
        by: dict = {}
        for b in beaten_rows:
            by.setdefault(b["planner"], []).append(b)
        for planner, bs in by.items():
            lines.append(
                f"- {planner}: "
                + "; ".join(
                    f"`{b['metric']}` {_num(b['mean_a'])} against {_num(b['mean_b'])}" for b in bs
                )
            )
        lines.append("")
    return "\n".join(lines)
