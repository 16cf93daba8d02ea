"""The planner benchmark: its optimum reference against a hand-worked case, and a smoke run."""

import json
import math

import numpy as np
import pytest

from planner import Disc, Polygon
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
def test_bench_smoke(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["--quick", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    for key in ("rrtx_vs_ompl_time_ratio", "tick_median_ms", "tick_p95_ms", "nodes_per_s"):
        assert key in res
    assert res["tick_nodes"] >= 300 and res["tick_median_ms"] > 0
    assert res["optimum_m"] > np.hypot(2.5, 14.0)  # longer than the straight line


def test_bench_bad_argument(capsys):
    assert main(["--seeds", "0"]) == 2
    assert "--seeds" in capsys.readouterr().err
