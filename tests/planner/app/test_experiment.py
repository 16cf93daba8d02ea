"""The experiment: the seeded scenario rule, the statistics, and a tiny resumable run."""

import csv
import math
import warnings

import numpy as np
import pytest
from scipy import stats

from planner.app import experiment as ex
from planner.sim import scenes
from planner.sim.simulation import OUTCOMES


@pytest.fixture(scope="module")
def hotel(biwi_dir):
    return scenes.biwi_hotel(biwi_dir)


@pytest.mark.biwi
def test_scenario_rule(hotel):
    a = ex.draw_scenarios(hotel, 12, seed=0)
    assert a == ex.draw_scenarios(hotel, 12, seed=0)  # deterministic
    assert a[:5] == ex.draw_scenarios(hotel, 5, seed=0)  # adding pairs keeps earlier ones
    assert a != ex.draw_scenarios(hotel, 12, seed=1)
    x0, x1, y0, y1 = hotel.bounds
    for sc in a:
        start, goal = np.array(sc.start), np.array(sc.goal)
        # Crossing: from one long edge to the other, within 3 m along the sidewalk.
        assert {round(start[0], 3), round(goal[0], 3)} == {round(x0 + 0.6, 3), round(x1 - 0.6, 3)}
        assert abs(goal[1] - start[1]) <= 3.0 + 1e-9
        hotel.check_free(start, "start")
        hotel.check_free(goal, "goal")
        assert hotel.crowd.t_first + 5 <= sc.t0 <= hotel.crowd.t_last - ex.TIME_LIMIT - 5
        # Someone comes within 1.5 m of the straight crossing in the first 6 s (brute force).
        near = []
        for tau in np.arange(0, 6.01, 0.1):
            _, poses, _ = hotel.crowd.state(sc.t0 + tau)
            for p in poses[:, :2]:
                s = np.clip((p - start) @ (goal - start) / np.sum((goal - start) ** 2), 0, 1)
                near.append(np.linalg.norm(p - start - s * (goal - start)))
        assert min(near) < 1.5


def test_mean_ci_matches_scipy_interval():
    rng = np.random.default_rng(1)
    x = rng.normal(2.0, 0.5, 23)
    mean, half, n = ex.mean_ci(np.concatenate([x, [np.nan]]))
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert n == 23
    assert mean == pytest.approx(x.mean(), rel=1e-12)
    assert mean - half == pytest.approx(lo, rel=1e-12) and mean + half == pytest.approx(hi)


def test_paired_comparison_known_shift():
    rng = np.random.default_rng(2)
    b = rng.normal(1.0, 1.0, 40)
    a = b + 0.5 + rng.normal(0, 0.01, 40)  # a is b shifted by 0.5: a certain difference
    a[3] = np.nan  # a run without the metric drops its pair
    r = ex.paired(a, b)
    assert r["n"] == 39
    d = np.delete(a - b, 3)
    assert r["mean"] == pytest.approx(d.mean(), rel=1e-12)
    assert r["mean"] == pytest.approx(0.5, abs=0.01)
    # the paired t-test by hand: t = mean / (sd / sqrt(n)), two-sided, n - 1 degrees of freedom
    t = d.mean() / (d.std(ddof=1) / np.sqrt(39))
    assert r["p_t"] == pytest.approx(2 * stats.t.sf(t, 38), rel=1e-9)
    # every difference is positive: of the 2^39 equally likely sign patterns under the null
    # only this one and its mirror are as extreme, so the exact two-sided p is 2 / 2^39
    assert np.all(d > 0) and r["p_wilcoxon"] == pytest.approx(2.0**-38, rel=1e-9)
    same = ex.paired(b, b)
    assert same["mean"] == 0 and math.isnan(same["p_t"])  # identical runs: no test, no claim


def test_a_constant_difference_has_p_zero_without_a_warning():
    # b + 0.3 - b is 0.3 only to rounding (a spread of about 1e-16): the t statistic would be
    # the rounding noise's, so the test's limit, p = 0, is returned, and nothing warns
    b = np.random.default_rng(1).uniform(0.2, 1.0, 30)
    a = b + 0.3
    assert np.ptp(a - b) > 0  # not exactly constant in floats
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = ex.paired(a, b)
    assert r["p_t"] == 0.0 and r["mean"] == pytest.approx(0.3, rel=1e-12)
    # a real spread, however small against the values, is tested as before
    a2 = a + np.linspace(0.0, 1e-6, 30)
    assert r["p_t"] < ex.paired(a2, b)["p_t"] < 1e-10


def rows_for(values: dict[str, list[float]], metric="min_clearance_center"):
    rows = []
    for cost, vs in values.items():
        for pair, v in enumerate(vs):
            rows.append({"pair": pair, "cost": cost, "outcome": "goal", metric: v, "success": True})
    return rows


def test_summary_table_means():
    rows = rows_for({"length": [1.0, 2.0, 3.0], "danger-sm": [2.0, 3.0, 4.5]})
    text = ex.summarize(rows, ["length", "danger-sm"])
    line = next(ln for ln in text.splitlines() if ln.startswith("| min_clearance_center |"))
    half = stats.t.ppf(0.975, 2) * np.std([1.0, 2.0, 3.0], ddof=1) / np.sqrt(3)
    assert f"2.000 ± {half:.3f}" in line
    assert "### danger-sm - length" in text
    diff = next(
        ln
        for ln in text.split("### danger-sm - length")[1].splitlines()
        if ln.startswith("| min_clearance_center |")
    )
    assert "1.167" in diff  # mean of (1, 1, 1.5)


def test_same_paths_counts_pairs_with_equal_length_and_closest_approach():
    # pair 0 the same; pair 1 the same length, another closest approach; pair 2 within 1 mm;
    # pair 3 undefined for one cost (an error row): not counted among the pairs of both
    length = {"path_length": [5.0, 6.0, 7.0, 8.0], "min_clearance_center": [0.4, 0.5, 0.6, 0.7]}
    sm = {"path_length": [5.0, 6.0, 7.0004, 8.0], "min_clearance_center": [0.4, 0.9, 0.6, 0.7]}
    rows = []
    for cost, m in (("length", length), ("danger-sm", sm)):
        for pair in range(4):
            rows.append(
                {
                    "pair": pair,
                    "cost": cost,
                    "outcome": "error" if (cost, pair) == ("danger-sm", 3) else "goal",
                    "error": "",
                    "path_length": m["path_length"][pair],
                    "min_clearance_center": m["min_clearance_center"][pair],
                }
            )
    assert ex.statistics(rows, ["length", "danger-sm"])["same_paths"]["danger-sm - length"] == 2
    text = ex.summarize(rows, ["length", "danger-sm"])
    assert "The same path (length and closest approach equal to 1 mm) in 2 of 3 pairs." in text


@pytest.mark.biwi
def test_tiny_experiment_is_resumable(tmp_path, biwi_dir):
    out = tmp_path / "exp"
    kw = dict(
        data_dir=str(biwi_dir),
        out_dir=out,
        docs_dir=None,
        n_pairs=2,
        costs=["length"],
        time_limit=2.0,
        n_init=200,
        workers=1,
        figures=False,
    )
    rows = ex.run_experiment(**kw)
    assert len(rows) == 2 and all(r["outcome"] in OUTCOMES for r in rows)
    with open(out / "results.csv") as f:
        first = list(csv.reader(f))
    ex.run_experiment(**kw)  # everything is done: nothing is run again
    with open(out / "results.csv") as f:
        assert list(csv.reader(f)) == first
    assert "| min_clearance_center |" in (out / "summary.md").read_text()
