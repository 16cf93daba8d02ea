"""The planner benchmark: its optimum reference against a hand-worked case, and a smoke run."""

import json
import math

import numpy as np
import pytest

from planner import Disc, Polygon
from planner.app import cli, results
from planner.app.bench import main, visibility_optimum


def test_visibility_optimum_around_one_disc_by_hand():
    """Tangent, arc, tangent: ``2 sqrt(d^2 - R^2) + R (pi - 2 acos(R / d))``."""
    d, r_ob, r_rob = 2.0, 0.3, 0.2
    big = r_ob + r_rob
    want = 2 * math.sqrt(d * d - big * big) + big * (math.pi - 2 * math.acos(big / d))
    got = visibility_optimum((-d, 0.0), (d, 0.0), [Disc((0.0, 0.0), r_ob)], r_rob, n_arc=720)
    assert got >= want  # circumscribed polygons: an upper bound ...
    assert got - want < 1e-5 * want  # ... within the polygon approximation


def test_visibility_optimum_straight_when_free():
    sq = Polygon([(5.0, 5.0), (6.0, 5.0), (6.0, 6.0), (5.0, 6.0)])
    assert visibility_optimum((0, 0), (3, 4), [sq], 0.2) == pytest.approx(5.0, rel=1e-12)


@pytest.mark.slow
def test_hrnav_bench_quick_has_every_figure_finite(tmp_path, capsys, data_root, monkeypatch):
    """``hrnav bench --quick``: every figure of the README's table, and every figure of the run,
    exists and is finite (the sizes are a smoke run's: the targets are not checked)."""
    monkeypatch.setenv("HRDANGER_DATA", str(data_root))  # the Hotel replay's figures too
    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--quick", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["runs"] == 1 and doc["quick"] is True
    figures = doc["figures"]
    for row in results.BENCH_TABLE:
        assert row.key in figures, row.key
    for key, fig in figures.items():
        values = fig["runs"][0] if "median" not in fig else [fig["median"]]
        values = values if isinstance(values, list) else [values]
        assert all(isinstance(v, (int, float)) for v in values), (key, fig)
        # finite, but a race's time to a path is inf when it is not reached within the limit
        ok = [math.isfinite(v) or (math.isinf(v) and results.may_be_infinite(key)) for v in values]
        assert all(ok), (key, fig)
    assert figures["tick_nodes"]["median"] >= 300 and figures["tick_median_ms"]["median"] > 0
    assert figures["optimum_m"]["median"] > np.hypot(2.5, 14.0)  # longer than the straight line
    assert "| figure (`hrnav bench` key) |" in capsys.readouterr().out


def test_bench_bad_argument(capsys):
    assert main(["--seeds", "0"]) == 2
    assert "--seeds" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, reason",
    [
        (["--runs", "0"], "--runs must be >= 1, got 0"),
        (["--resume"], "--resume needs --json FILE, got none"),
        (["--soak", "-1"], "--soak must be >= 0, got -1"),
    ],
)
def test_hrnav_bench_bad_input_one_line(capsys, argv, reason):
    assert cli.main(["bench", *argv]) == 2
    err = capsys.readouterr().err
    assert reason in err and len(err.strip().splitlines()) == 1, err
