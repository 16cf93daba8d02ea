"""The claims' fixed rules (planner.app.claims) on hand-built benchmark rows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.app import claims


def test_the_verdict_rule():
    assert claims.verdict(+1, [+1, 0, +1]) == "supported"
    assert claims.verdict(+1, [+1, -1]) == "mixed"  # pooled for, one cell against
    assert claims.verdict(0, [+1, 0]) == "mixed"  # only some cells for
    assert claims.verdict(0, [0, -1]) == "not supported"
    assert claims.verdict(-1, [+1, +1]) == "not supported"  # pooled against


def test_holm_by_hand():
    # sorted 0.01, 0.03, 0.04 -> 3 x 0.01, 2 x 0.03, max(0.06, 1 x 0.04)
    assert claims.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    adjusted = claims.holm([0.5, math.nan, 0.2])  # NaN neither counts nor changes
    assert adjusted[0] == pytest.approx(0.5) and math.isnan(adjusted[1])
    assert adjusted[2] == pytest.approx(0.4)
    assert claims.holm([0.9, 0.8]) == pytest.approx([1.0, 1.0])  # capped at 1


def _rows(values, metric, sha=None):
    """Rows of ``values[(scene, planner)] = array over pairs`` on ``metric``."""
    rows = []
    for (scene, planner), xs in values.items():
        for i, x in enumerate(xs):
            rows.append(
                {
                    "scene": scene,
                    "pedestrians": "replay",
                    "planner": planner,
                    "pair": i,
                    "seed": 0,
                    "outcome": "goal",
                    metric: float(x),
                    "trajectory_sha": (sha or {}).get((scene, planner, i), f"{scene}{planner}{i}"),
                }
            )
    return rows


def test_a_comparative_claim_pooled_and_per_cell():
    rng = np.random.default_rng(0)
    base = rng.uniform(0.5, 2.0, 20)
    noise = lambda: rng.normal(0.0, 0.05, 20)  # noqa: E731
    # the SM stands still 0.5 s less in both scenes: supported
    both = {
        ("a", "rrtx-length"): base,
        ("a", "rrtx-sm"): base - 0.5 + noise(),
        ("b", "rrtx-length"): base,
        ("b", "rrtx-sm"): base - 0.5 + noise(),
    }
    j = claims.judge(_rows(both, "time_not_moving"))["continuous"]
    assert j["verdict"] == "supported" and j["cells_for"] == 2 and j["pooled"]["n"] == 40
    assert j["pooled"]["mean"] == pytest.approx(
        np.mean(
            np.concatenate([both[("a", "rrtx-sm")], both[("b", "rrtx-sm")]]) - np.r_[base, base]
        )
    )
    # scene b goes the other way, more strongly: pooled against -> not supported
    against = dict(both)
    against[("b", "rrtx-sm")] = base + 1.0 + noise()
    j = claims.judge(_rows(against, "time_not_moving"))["continuous"]
    assert (j["cells_for"], j["cells_against"]) == (1, 1) and j["verdict"] == "not supported"
    # scene b no different: pooled still for, no cell against -> supported; with b against
    # only weakly (pooled still for) -> mixed
    weak = dict(both)
    weak[("b", "rrtx-sm")] = base + 0.1 + noise()
    j = claims.judge(_rows(weak, "time_not_moving"))["continuous"]
    assert j["pooled"]["mean"] < 0 and j["pooled"]["p_t"] < 0.05
    assert j["cells_against"] == 1 and j["verdict"] == "mixed"


def test_the_models_claim_counts_significant_comparisons_and_identical_runs():
    rng = np.random.default_rng(1)
    base = rng.uniform(0.2, 1.0, 30)
    metric = "min_distance"
    values = {("a", "rrtx-sm"): base, ("a", "rrtx-gmr"): base, ("a", "rrtx-gmm"): base + 0.3}
    sha = {("a", p, i): f"same{i}" for p in ("rrtx-sm", "rrtx-gmr") for i in range(30)}
    m = claims.judge(_rows(values, metric, sha))["models"]
    # only min_distance is in the rows; GMM's differs (every difference 0.3: p = 0), GMR's not
    assert m["tested"] == 2 and m["significant"] == 1
    assert m["significant_list"] == ["rrtx-gmm min_distance"]
    assert m["verdict"] == "not supported"  # 1 of 2 comparisons: at least half
    assert m["identical"]["rrtx-gmr"] == {"same": 30, "both": 30}
    assert m["identical"]["rrtx-gmm"] == {"same": 0, "both": 30}


def test_beaten_lists_where_another_planner_is_better_than_the_sm():
    rng = np.random.default_rng(2)
    base = rng.uniform(5.0, 9.0, 25)
    values = {
        ("a", "rrtx-sm"): base,
        ("a", "orca"): base - 1.0 + rng.normal(0, 0.1, 25),  # faster: beats the SM
        ("a", "rrtx-length"): base + 1.0 + rng.normal(0, 0.1, 25),  # slower: does not
    }
    rows = _rows(values, "time_to_goal")
    (b,) = claims.beaten(rows)
    assert b["planner"] == "orca" and b["metric"] == "time_to_goal" and b["mean"] < 0
    text = claims.markdown(claims.judge(rows), [b])
    assert f"- orca: `time_to_goal` {b['mean_a']:.3f} against {b['mean_b']:.3f}" in text
    assert text.count("| **") == 4  # one verdict per claim
