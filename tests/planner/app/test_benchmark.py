"""The benchmark's machinery (planner.app.benchmark): plan, CSV, resume, Dask, summary."""

from __future__ import annotations

import dataclasses
import functools
import sys
import types

import cloudpickle
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from planner.app import benchmark as bm
from planner.app import benchmark_figures
from planner.sim import metrics as metrics_mod

# the fake runs below go to Dask workers by value (this module is not importable there)
cloudpickle.register_pickle_by_value(sys.modules[__name__])

PLANNERS = ("rrtx-sm", "rrtx-length", "orca")


def fake_simulate(job, scene, fail=()):
    """A stand-in run: a straight drive whose speed depends on the planner, its metrics by
    ``compute_metrics``; ``fail`` lists planners that raise."""
    if job.planner in fail:
        raise RuntimeError(f"{job.planner} broke")
    speed = {"rrtx-sm": 1.0, "rrtx-length": 1.5, "orca": 2.0}[job.planner]
    start, goal = np.array(job.scenario.start), np.array(job.scenario.goal)
    d = np.linalg.norm(goal - start)
    n = int(np.ceil(d / (speed * 0.1))) + 1
    s = np.minimum(np.arange(n) * speed * 0.1, d)
    xy = start + (goal - start) / d * s[:, None]
    t = 0.1 * np.arange(n)
    m = metrics_mod.compute_metrics(t, xy, start, goal, tick_ms=np.full(n, 3.0 + job.scenario.pair))
    return types.SimpleNamespace(metrics=m, outcome="goal", t=t, xy=xy)


def _kernel(x):
    return jnp.cumsum(jnp.sin(x) * jnp.cos(2.0 * x)) / (1.0 + x)


def compiling_simulate(job, scene):
    """``fake_simulate`` after one jitted kernel, the same in every run (a stand-in for the
    danger kernels: what the persistent compilation cache should answer)."""
    jax.block_until_ready(jax.jit(_kernel)(jnp.linspace(0.0, 1.0, 37)))
    return fake_simulate(job, scene)


def _run(tmp_path, client_kw, simulate=fake_simulate, time_limit_=10.0, **kw):
    runner = functools.partial(bm.run_job, simulate=functools.partial(simulate, **kw))
    return bm.run_benchmark(
        ["sidewalk"],
        ["replay", "reactive"],
        list(PLANNERS),
        tmp_path,
        all_planners=PLANNERS,
        n_pairs=2,
        n_seeds=2,
        time_limit=time_limit_,
        runner=runner,
        figures=False,
        log=lambda *_: None,
        **client_kw,
    )


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    local = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        scheduler_kwargs={"dashboard": False},
    )
    yield local
    local.close()


def test_every_combination_once_on_a_local_cluster(tmp_path, cluster):
    rows = _run(tmp_path, {"scheduler": cluster.scheduler_address})
    assert len(rows) == 1 * 2 * 3 * 2 * 2
    assert len({bm.row_key(r) for r in rows}) == len(rows)
    header = (tmp_path / "results.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == bm.CSV_COLUMNS
    for r in rows:
        assert r["outcome"] == "goal" and r["error"] is None
        for c in ("success", "timeout", "path_length_ratio", "tick_ms_median", "wall_s"):
            assert r[c] is not None, c
    # the same pairs for every planner and mode
    by_unit = {}
    for r in rows:
        by_unit.setdefault((r["pair"], r["seed"]), set()).add((r["start_x"], r["goal_y"], r["t0"]))
    assert all(len(v) == 1 for v in by_unit.values())
    # the summary is a function of the CSV: regenerated, it is the same text
    text = (tmp_path / "summary.md").read_text()
    assert text == bm.summarize(bm.read_results(tmp_path / "results.csv"))
    assert "## sidewalk, reactive pedestrians" in text and "Paired differences" in text
    # each fake drive advances v * 0.1 m a tick (1, 1.5, 2 m/s) and arrives once within
    # GOAL_TOLERANCE (0.2 m): time_to_goal = 0.1 ceil((d - 0.2) / (0.1 v)), d the pair's
    # distance, as every row says (rrtx-length's about 2/3 of rrtx-sm's)
    speed = {"rrtx-sm": 1.0, "rrtx-length": 1.5, "orca": 2.0}
    for r in rows:
        d = np.hypot(r["goal_x"] - r["start_x"], r["goal_y"] - r["start_y"])
        want = 0.1 * np.ceil((d - 0.2) / (0.1 * speed[r["planner"]]) - 1e-9)
        assert r["time_to_goal"] == pytest.approx(want, abs=1e-9), r["planner"]
    assert "| time_to_goal |" in text


def test_resume_runs_only_what_is_missing(tmp_path, cluster):
    client = {"scheduler": cluster.scheduler_address}
    rows = _run(tmp_path, client)
    path = tmp_path / "results.csv"
    lines = path.read_text().splitlines(keepends=True)
    # keep 10 finished rows and half of the 11th, as a kill during a write would
    path.write_text("".join(lines[:11]) + lines[11][: len(lines[11]) // 2])
    kept = lines[:11]
    again = _run(tmp_path, client)
    assert len(again) == len(rows)
    assert path.read_text().splitlines(keepends=True)[:11] == kept
    assert sorted(map(bm.row_key, again)) == sorted(map(bm.row_key, rows))


def test_a_failing_run_is_an_error_row(tmp_path, cluster):
    rows = _run(tmp_path, {"scheduler": cluster.scheduler_address}, fail=("orca",))
    errors = [r for r in rows if r["outcome"] == "error"]
    assert len(errors) == 8 and all(r["planner"] == "orca" for r in errors)
    assert errors[0]["error"] == "RuntimeError: orca broke"
    assert "## Errors" in (tmp_path / "summary.md").read_text()
    # kept on resume, rerun with retry_errors
    assert len(_run(tmp_path, {"scheduler": cluster.scheduler_address})) == len(rows)
    rows = _run(tmp_path, {"scheduler": cluster.scheduler_address, "retry_errors": True})
    assert not [r for r in rows if r["outcome"] == "error"]


@pytest.mark.slow
def test_a_second_cluster_compiles_nothing_with_the_persistent_cache(tmp_path):
    # each worker sets up the command line's cache (HRNAV_JAX_CACHE): a fresh cluster on the
    # same cache (new processes, nothing compiled in memory) compiles nothing, only reads
    distributed = pytest.importorskip("distributed")
    cache = tmp_path / "jax-cache"

    def benchmark_on_a_new_cluster(out):
        with distributed.LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # its HTTP server on a free port
            scheduler_kwargs={"dashboard": False},
            env={"HRNAV_JAX_CACHE": str(cache)},
        ) as local:
            return _run(out, {"scheduler": local.scheduler_address}, simulate=compiling_simulate)

    first = benchmark_on_a_new_cluster(tmp_path / "first")
    assert sum(r["compiles"] for r in first) >= 1
    assert max(r["compile_s"] for r in first) > 0
    assert any(cache.iterdir())
    second = benchmark_on_a_new_cluster(tmp_path / "second")
    assert len(second) == len(first)
    assert [r["compiles"] for r in second] == [0] * len(second)
    for r in first + second:
        assert r["outcome"] == "goal"
        assert r["wall_s"] == pytest.approx(r["compile_s"] + r["run_s"], abs=2e-4)


def test_bad_input_writes_nothing(tmp_path):
    out = tmp_path / "out"
    for kw, message in (
        ({"scenes_": ["nowhere"]}, "scenes must be among"),
        ({"planners": ["astar"]}, "planners must be among"),
        ({"pedestrians": ["ghosts"]}, "pedestrians must be among"),
        ({"scheduler": "tcp://127.0.0.1:9"}, "scheduler 'tcp://127.0.0.1:9' does not answer"),
    ):
        args = {"scenes_": ["sidewalk"], "pedestrians": ["replay"], "planners": ["orca"]}
        args.update(kw)
        with pytest.raises(ValueError, match=message):
            bm.run_benchmark(
                args.pop("scenes_"),
                args.pop("pedestrians"),
                args.pop("planners"),
                out,
                all_planners=PLANNERS,
                n_pairs=1,
                log=lambda *_: None,
                **args,
            )
        assert not out.exists()


def test_the_overlay_draws_the_scenario_of_its_trajectories():
    # the kept trajectories are pair 0 of the first seed; rows come in completion order
    rows = [
        {"scene": "s", "pair": 0, "seed": 1, "t0": 5.0},
        {"scene": "t", "pair": 0, "seed": 0, "t0": 6.0},
        {"scene": "s", "pair": 1, "seed": 0, "t0": 7.0},
        {"scene": "s", "pair": 0, "seed": 0, "t0": 8.0},
    ]
    assert benchmark_figures.overlay_row(rows, "s", 0)["t0"] == 8.0
    assert benchmark_figures.overlay_row(rows, "s", 1)["t0"] == 5.0
    assert benchmark_figures.overlay_row(rows, "u", 0) is None


def test_error_bars_are_cut_at_the_metric_range():
    # hand-worked: a share of 0.5 ± 2 spans [0, 1]; 0.1 ± 0.05 is inside; unbounded is kept
    e = benchmark_figures.clipped_errors([0.5, 0.1, np.nan], [2.0, 0.05, 1.0], (0.0, 1.0))
    np.testing.assert_allclose(e[:, :2], [[0.5, 0.05], [0.5, 0.05]])
    assert np.isnan(e[:, 2]).all()
    e = benchmark_figures.clipped_errors([-0.2, 3.0], [1.0, 1.0], (None, None))
    np.testing.assert_allclose(e, [[1.0, 1.0], [1.0, 1.0]])
    assert set(benchmark_figures.DOMAIN) == {m for m, _ in benchmark_figures.CHART}


def test_trajectory_fingerprint_is_equal_for_equal_paths_only():
    t = 0.1 * np.arange(5)
    xy = np.column_stack([t, 2 * t])
    assert bm.trajectory_sha(t, xy) == bm.trajectory_sha(t.copy(), xy + 4e-4)  # within 1 mm
    assert bm.trajectory_sha(t, xy) != bm.trajectory_sha(t, xy + [0.0, 0.002])
    assert bm.trajectory_sha(t, xy) != bm.trajectory_sha(t + 0.1, xy)  # the same path later


def test_the_summary_counts_identical_trajectories(tmp_path, cluster):
    def same_speed(job, scene):
        # orca drives exactly as rrtx-sm does; rrtx-length does not
        planner = "rrtx-sm" if job.planner == "orca" else job.planner
        return fake_simulate(dataclasses.replace(job, planner=planner), scene)

    rows = _run(tmp_path, {"scheduler": cluster.scheduler_address}, simulate=same_speed)
    assert all(len(r["trajectory_sha"]) == 16 for r in rows)
    text = bm.summarize(rows)
    section = text[text.index("## Identical trajectories") :]
    # 2 pairs x 2 seeds per scene and mode: every one identical for rrtx-sm and orca only
    assert "| sidewalk | replay | rrtx-sm = orca | 4 / 4 |" in section
    assert "| sidewalk | reactive | rrtx-sm = orca | 4 / 4 |" in section
    assert "rrtx-length" not in section


def test_a_resume_with_other_settings_is_refused_before_running(tmp_path, cluster):
    client = {"scheduler": cluster.scheduler_address}
    _run(tmp_path, client)
    before = (tmp_path / "results.csv").read_text()
    with pytest.raises(ValueError, match="holds runs with --nodes 500, this benchmark asks 2000"):
        bm.check_settings(bm.read_results(tmp_path / "results.csv"), 10.0, 2000, 0.0, "x")
    with pytest.raises(ValueError, match="--latency 0.0, this benchmark asks measured"):
        bm.check_settings(bm.read_results(tmp_path / "results.csv"), 10.0, 500, "measured", "x")
    with pytest.raises(ValueError, match="--time-limit 10, this benchmark asks 20"):
        _run(tmp_path, client, time_limit_=20.0)
    assert (tmp_path / "results.csv").read_text() == before


def _configs_seen(monkeypatch) -> tuple[list, object]:
    """The ``RunConfig`` of every run ``simulate_job`` hands the simulation (which is faked:
    it returns ``"result"``), and the sidewalk scene to plan jobs on."""
    seen = []

    def fake(scene, cfg):
        seen.append(cfg)
        return "result"

    monkeypatch.setattr(bm.planners_mod, "simulate", fake)
    return seen, bm.load_scene("sidewalk", None)


def test_the_sampling_reaches_every_run_and_a_resume_keeps_it(monkeypatch):
    seen, scene = _configs_seen(monkeypatch)
    jobs = bm.plan_jobs({"sidewalk": scene}, ["replay"], ["rrtx-sm"], 1, range(1), 5.0, 100, None,
                        0.0, "spatial")  # fmt: skip
    assert [j.sampling for j in jobs] == ["spatial"]
    assert bm.simulate_job(jobs[0], scene) == "result"
    assert [c.sampling for c in seen] == ["spatial"]
    row = {"time_limit": "5.0", "nodes": "100", "latency": "0.0", "sampling": "spatial",
           "retime": True}  # fmt: skip
    bm.check_settings([row], 5.0, 100, 0.0, "x", "spatial")
    with pytest.raises(ValueError, match="--sampling spatial, this benchmark asks spacetime"):
        bm.check_settings([row], 5.0, 100, 0.0, "x", "spacetime")
    # a row from before the column: the paper's spatial sampling, the only one then
    legacy = {k: v for k, v in row.items() if k != "sampling"}
    bm.check_settings([legacy], 5.0, 100, 0.0, "x", "spatial")
    with pytest.raises(ValueError, match="--sampling spatial"):
        bm.check_settings([legacy], 5.0, 100, 0.0, "x", "spacetime")


def test_the_retiming_reaches_every_run_and_a_resume_keeps_it(monkeypatch):
    seen, scene = _configs_seen(monkeypatch)
    for retime in (False, True):
        jobs = bm.plan_jobs({"sidewalk": scene}, ["replay"], ["rrtx-sm"], 1, range(1), 5.0, 100,
                            None, 0.0, "spacetime", retime)  # fmt: skip
        assert [j.retime for j in jobs] == [retime]
        assert bm.simulate_job(jobs[0], scene) == "result" and seen[-1].retime is retime
        assert bm._base_row(jobs[0])["retime"] is retime
    # as the results file gives it back (text parsed to a boolean)
    row = {"time_limit": "5.0", "nodes": "100", "latency": "0.0", "sampling": "spacetime"}
    on = {**row, "retime": bm._parse("retime", "True")}
    bm.check_settings([on], 5.0, 100, 0.0, "x", "spacetime", True)
    with pytest.raises(ValueError, match="holds runs with retiming on, this benchmark asks off"):
        bm.check_settings([on], 5.0, 100, 0.0, "x", "spacetime", False)
    # a row from before the column followed its plans' own timing
    bm.check_settings([row], 5.0, 100, 0.0, "x", "spacetime", False)
    with pytest.raises(ValueError, match="retiming off, this benchmark asks on"):
        bm.check_settings([row], 5.0, 100, 0.0, "x", "spacetime", True)


def test_the_latency_reaches_every_run(monkeypatch):
    seen, scene = _configs_seen(monkeypatch)
    jobs = bm.plan_jobs({"sidewalk": scene}, ["replay"], ["orca"], 1, range(1), 5.0, 100, None,
                        "measured")  # fmt: skip
    assert [j.latency for j in jobs] == ["measured"]
    assert bm.simulate_job(jobs[0], scene) == "result"
    assert [c.latency for c in seen] == ["measured"]


def test_side_switches_and_late_ticks_reach_the_row_and_the_summary():
    scene = bm.load_scene("sidewalk", None)
    jobs = bm.plan_jobs({"sidewalk": scene}, ["replay"], list(PLANNERS), 2, range(1), 10.0, 500,
                        None, "measured")  # fmt: skip

    def late_simulate(job, scene):
        # rrtx-sm's plan flips side twice in pair 1, and pair 1's planning calls run late
        result = fake_simulate(job, scene)
        pair = job.scenario.pair
        result.metrics.update(
            side_switches=2 * pair if job.planner == "rrtx-sm" else 0,
            ticks_late=3 * pair if job.planner != "orca" else 0,
        )
        return result

    rows = [bm.run_job(j, simulate=late_simulate) for j in jobs]
    by = {(r["planner"], r["pair"]): r for r in rows}
    assert by[("rrtx-sm", 1)]["side_switches"] == 2 and by[("rrtx-sm", 0)]["side_switches"] == 0
    assert by[("rrtx-length", 1)]["ticks_late"] == 3
    text = bm.summarize(rows)
    # the mean of 0 and 2 switches in the metric table, rrtx-sm first
    assert "| side_switches | 1.000 ± 12.706 | 0.000" in text
    cost = text[text.index("## Cost of a run") :]
    # one of the two runs of each RRTX planner had late ticks (3 of them), orca none
    assert "| 1 / 2 | 3 |" in cost.split("| rrtx-sm |")[1].splitlines()[0]
    assert "| 0 / 2 | 0 |" in cost.split("| orca |")[1].splitlines()[0]
