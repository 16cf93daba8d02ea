"""The planner benchmark: its optimum reference against a hand-worked case, and a smoke run."""

import json
import math

import numpy as np
import pytest
from scipy.special import erf

from planner import Disc, Polygon
from planner.app import cli, engine_bench, results
from planner.app.bench import (
    crowd_tick_benchmark,
    growth_rates,
    main,
    ompl_time_to,
    python_validity,
    race_problems,
    rrtx_time_to,
    scaling_markdown,
    tick_scaling,
    visibility_optimum,
)
from planner.constants import ROBOT_RADIUS
from planner.obstacles import points_in_collision, segments_in_collision
from planner.rrtx import RRTX
from planner.spaces import Euclidean2D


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
@pytest.mark.timeout(1200)  # every benchmark at smoke sizes, several minutes on a loaded machine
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
    for key in (  # the planner benchmarks' figures beside the table's
        "rrtx_vs_ompl_time_ratio",
        "rrtx_vs_ompl_informed_time_ratio",
        "tick_median_ms",
        "tick_p95_ms",
        "nodes_per_s",
        "nodes_per_s_2d",
        "nodes_per_s_spacetime_danger",
        "plaza_tick_median_ms_4",
        "host_sort_ms_before_replay",  # the host's speed just before the replay ticks
        "host_loop_ms_before_replay",
    ):
        assert key in figures, key
    assert figures["tick_nodes"]["median"] >= 300 and figures["tick_median_ms"]["median"] > 0
    assert figures["optimum_m"]["median"] > np.hypot(2.5, 14.0)  # longer than the straight line
    assert "| figure (`hrnav bench` key) |" in capsys.readouterr().out


@pytest.mark.slow
def test_hrnav_bench_host_check_one_fresh_process(tmp_path, capsys, data_root, monkeypatch):
    """``hrnav bench --host-check FILE --runs 1 --quick``: one fresh process reads the host's
    speed, times the smoke-sized Hotel replay ticks and reads it again; its row is in FILE and
    in the table printed (a single row has no correlation)."""
    monkeypatch.setenv("HRDANGER_DATA", str(data_root))
    path = tmp_path / "host.jsonl"
    assert cli.main(["bench", "--host-check", str(path), "--runs", "1", "--quick"]) == 0
    (row,) = [json.loads(line) for line in path.read_text().splitlines()]
    assert all(v > 0 for v in row["sort_ms"] + row["loop_ms"])
    assert 0 < row["tick_ms_median"] <= row["tick_ms_p95"]
    out = capsys.readouterr().out
    assert f"| 1 | {row['sort_ms'][0]:.1f} / {row['sort_ms'][1]:.1f} |" in out
    assert "correlates undefined with the sort's mean reading" in out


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


def test_gap_map_optimum_by_hand():
    """The narrow gap's optimum is the straight line through the gap (7 m: the gap's free band
    for the robot's centre, |y - 5| <= 0.2, holds it), and it is a narrow passage: 0.25 m off
    the line, the straight path is blocked and the optimum leaves the line."""
    _, obstacles, start, goal = race_problems()["gap"]
    assert visibility_optimum(start, goal, obstacles, ROBOT_RADIUS) == pytest.approx(7.0, rel=1e-12)
    off = (start[0], start[1] + 0.25), (goal[0], goal[1] + 0.25)
    assert segments_in_collision(np.array([off[0]]), np.array([off[1]]), obstacles, ROBOT_RADIUS)[0]
    assert visibility_optimum(*off, obstacles, ROBOT_RADIUS) > 7.0 + 1e-6


@pytest.mark.parametrize("name", ["hotel", "disc", "gap"])
def test_python_validity_is_points_in_collision(name):
    """The OMPL baseline's plain Python checker flags the same points as the planner's
    vectorised one, on uniform points and on points near every obstacle's boundary."""
    bounds, obstacles, _, _ = race_problems()[name]
    rng = np.random.default_rng(3)
    (x0, x1), (y0, y1) = bounds
    pts = [np.c_[rng.uniform(x0, x1, 4000), rng.uniform(y0, y1, 4000)]]
    for ob in obstacles:
        c, rad = ob.bounding_circle()
        pts.append(np.asarray(c) + rng.normal(size=(2000, 2)) * (rad + ROBOT_RADIUS))
    pts = np.concatenate(pts)
    valid = python_validity(obstacles, ROBOT_RADIUS)
    got = np.array([not valid(p) for p in pts.tolist()])
    want = points_in_collision(pts, obstacles, ROBOT_RADIUS)
    assert 0 < want.sum() < want.size
    assert np.array_equal(got, want)


def test_ompl_and_rrtx_reach_a_loose_target_on_the_disc_map():
    """Both racers stop at the first path within the target, and OMPL's path is no shorter
    than the visibility optimum (the reference is a lower bound for any free path)."""
    pytest.importorskip("ompl")
    prob = race_problems()["disc"]
    opt = visibility_optimum(prob[2], prob[3], prob[1])
    t, best = ompl_time_to(opt * 1.05, 0, 20.0, prob)
    assert np.isfinite(t) and opt * (1 - 1e-4) <= best <= opt * 1.05
    t, n = rrtx_time_to(opt * 1.05, 0, 20.0, prob)
    assert np.isfinite(t) and n > 0
    # the same RRTX grown again by the same 25-sample steps: within the target at n nodes,
    # not 25 samples before, and no shorter than the optimum (the path its graph holds)
    bounds, obstacles, start, goal = prob
    again = RRTX(Euclidean2D(bounds), start, goal, obstacles, epsilon=0.0, seed=0,
                 robot_radius=ROBOT_RADIUS, informed=True)  # fmt: skip
    costs = []
    while again.n < n:
        again.grow(25)
        costs.append(again.path_cost())
    assert again.n == n and opt * (1 - 1e-9) <= costs[-1] <= opt * 1.05
    assert len(costs) == 1 or costs[-2] > opt * 1.05


def test_crowd_tick_and_growth_rates_smoke():
    """Small sizes; the timings are the machine's, so what is checked is what holds whatever
    they are: the engine's time is part of each tick's (so its median is no larger), people
    in view recost edges, and the graph reaches its size."""
    c = crowd_tick_benchmark(3, n_nodes=150, n_ticks=3, warmup=1)
    assert c["nodes"] >= 150 and c["edges"] >= c["nodes"] - 1  # at least a tree's edges
    assert 0 < c["engine_median_ms"] <= c["median_ms"] <= c["p95_ms"]
    assert c["recosted_median"] > 0 and c["cpu_median_ms"] > 0
    g = growth_rates(n_2d=300, n_st=150, n_humans=2)
    assert g["nodes_per_s_2d"] > 0 and g["nodes_per_s_spacetime_danger"] > 0


def test_tick_scaling_writes_rows_as_it_goes_and_resumes(tmp_path):
    """Each row is on disk once measured; a second run with the same sizes reads it back
    instead of measuring again (the timings are the stored ones, bit for bit)."""
    path = tmp_path / "rows.jsonl"
    kw = dict(nodes=(150,), n_people_fixed=2, n_nodes_fixed=150, n_ticks=2, path=str(path))
    first = tick_scaling(people=(2,), say=lambda *a: None, **kw)
    assert len(path.read_text().splitlines()) == 1 and first[0]["people"] == 2
    again = tick_scaling(people=(2,), say=lambda *a: None, **kw)
    assert again == first
    table = scaling_markdown(again)
    assert table.count("\n") == 3 and "| 2 | 150 |" in table.replace(",", "")
    assert main(["--scaling", str(path), "--ticks", "0"]) == 2


def test_erf_roofline_evaluates_every_point():
    """The erf roofline (``engine_bench.erf_sum``) computes an ``erf`` for every value: its sum
    equals SciPy's float64 ``erf`` summed over the same float32 values (to float32 rounding
    of a sum of 1e5 terms), and the sum of the first half and of the second add up to it."""
    x = np.random.default_rng(3).uniform(-4, 4, 100_000).astype(np.float32)
    got = float(engine_bench.erf_sum(x))
    want = float(np.sum(erf(x.astype(np.float64))))
    assert abs(got - want) <= 1e-6 * np.sum(np.abs(erf(x.astype(np.float64)))) + 1e-3
    halves = float(engine_bench.erf_sum(x[:50_000])) + float(engine_bench.erf_sum(x[50_000:]))
    assert abs(got - halves) <= 1e-2


ZEN3 = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 25
model\t\t: 1
model name\t: AMD EPYC
flags\t\t: fpu sse2 avx fma avx2 sha_ni vaes

processor\t: 1
model name\t: another block
"""


def test_cpu_description_names_family_model_and_vector_extension(tmp_path):
    """The first processor's model name, family and model from Linux's cpuinfo, with its widest
    vector extension (AVX-512 over AVX2); the platform's name without the file."""
    info = tmp_path / "cpuinfo"
    info.write_text(ZEN3)
    assert engine_bench.cpu_description(str(info)) == "AMD EPYC (family 25, model 1), AVX2"
    info.write_text(ZEN3.replace("model\t\t: 1", "model\t\t: 17").replace("vaes", "avx512f"))
    assert engine_bench.cpu_description(str(info)) == "AMD EPYC (family 25, model 17), AVX-512"
    info.write_text("processor\t: 0\nmodel name\t: Some CPU\nflags\t\t: fpu sse2\n")
    assert engine_bench.cpu_description(str(info)) == "Some CPU"
    missing = engine_bench.cpu_description(str(tmp_path / "absent"))
    assert missing and "family" not in missing
    assert engine_bench.machine().startswith(engine_bench.cpu_description() + ", ")
