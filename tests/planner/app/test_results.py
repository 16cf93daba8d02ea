"""Results files: every committed one equals its rendering from its data file, and the
rendering mechanism itself on hand-worked cases."""

import json
import math
import subprocess

import pytest

from planner.app import bench_runs, benchmark, cli, engine_bench, results

ROOT = results.repository_root()


@pytest.mark.parametrize("entry", results.RESULTS, ids=lambda e: e.path)
def test_committed_file_equals_its_rendering_from_its_data(entry):
    """Fails on any difference: a figure edited by hand, or a data file re-measured without
    re-rendering (``hrnav results`` re-renders them all)."""
    committed = (ROOT / entry.path).read_text()
    rendered = results.render(entry, ROOT)
    assert rendered == committed, f"{entry.path} differs from its rendering: run hrnav results"


def test_every_source_names_a_committed_file_and_its_command():
    for source in results.SOURCES.values():
        assert (ROOT / source.path).is_file(), source.path
        assert source.command.startswith("hrnav "), source.command
    for entry in results.RESULTS:
        assert set(entry.sources) <= set(results.SOURCES), entry.path


def test_every_generated_region_of_a_file_has_a_renderer():
    for entry in results.RESULTS:
        text = (ROOT / entry.path).read_text()
        names = {m["name"] for m in results.BLOCK.finditer(text)}
        assert names == set(entry.blocks), entry.path
        for name in names:  # each block opened once and closed once
            assert text.count(f"<!-- begin {name} -->") == text.count(f"<!-- end {name} -->") == 1


def test_render_text_hand_worked():
    text = (
        "Speed: <!--{bench[ratio]:.0f}-->old<!--/-->x, then <!--{bench[ms]:.1f}-->9<!--/--> ms.\n"
        "<!-- begin table -->\nstale line\n<!-- end table -->\nafter\n"
    )
    context = {"bench": {"ratio": 35.4, "ms": 24.25}, "rows": ["a", "b"]}
    blocks = {"table": lambda c: "\n".join(f"| {r} |" for r in c["rows"])}
    got = results.render_text(text, context, blocks)
    assert got == (
        "Speed: <!--{bench[ratio]:.0f}-->35<!--/-->x, then <!--{bench[ms]:.1f}-->24.2<!--/--> ms.\n"
        "<!-- begin table -->\n| a |\n| b |\n<!-- end table -->\nafter\n"
    )
    assert results.render_text(got, context, blocks) == got  # a fixed point
    with pytest.raises(KeyError, match="no renderer for the block 'table'"):
        results.render_text(text, context, {})
    with pytest.raises(KeyError, match="nope"):
        results.render_text("<!--{bench[nope]}-->1<!--/-->", context, {})


def _doc(values_per_run):
    return bench_runs.aggregate([{"a": v, "machine": "m", "quick": False} for v in values_per_run])


def test_aggregate_medians_ranges_and_runs():
    runs = [
        {"ratio": 30.0, "n": 3, "times": [1.0, 2.0], "machine": "cpu", "quick": False},
        {"ratio": 40.0, "n": 3, "times": [1.5], "machine": "cpu", "quick": False},
        {"ratio": 20.0, "n": 3, "times": [], "machine": "cpu", "quick": False, "late": math.nan},
    ]
    doc = bench_runs.aggregate(runs, {"commit": "abc"})
    assert doc["runs"] == 3 and doc["commit"] == "abc"
    assert doc["machine"] == "cpu" and doc["quick"] is False
    assert doc["figures"]["ratio"] == {
        "median": 30.0,
        "min": 20.0,
        "max": 40.0,
        "runs": [30.0, 40.0, 20.0],
    }
    assert doc["figures"]["n"]["median"] == 3.0
    assert doc["figures"]["times"] == {"runs": [[1.0, 2.0], [1.5], []]}
    # a figure missing from some runs, or NaN in one, keeps its runs; the stats skip the NaN
    assert doc["figures"]["late"]["runs"][0] is None
    one = bench_runs.aggregate([{"x": 1.0}, {"x": math.nan}, {"x": 3.0}])
    assert one["figures"]["x"]["median"] == 2.0 and math.isnan(one["figures"]["x"]["runs"][1])


def test_bench_table_formats_ranges_cpu_and_targets():
    doc = bench_runs.aggregate(
        [
            {"r": 35.2, "r_cpu": 50.0, "t": 31.0},
            {"r": 18.0, "r_cpu": 40.0, "t": 29.0},
            {"r": 40.7, "r_cpu": 45.0, "t": 20.0},
        ]
    )
    rows = [
        results.BenchRow("r", "a ratio", ">= 20", "{:.0f}x", cpu=True),
        results.BenchRow("t", "a tick", "<= 30", "{:.1f} ms"),
    ]
    table = results.bench_table(doc, rows).splitlines()
    assert table[2] == "| a ratio (`r`) | **35x** (18x-41x) | 45x | >= 20: met |"
    assert table[3] == "| a tick (`t`) | **29.0 ms** (20.0 ms-31.0 ms) |  | <= 30: met |"
    doc["figures"]["t"]["median"] = 30.5
    assert results.bench_table(doc, rows).splitlines()[3].endswith("| <= 30: **missed** |")
    with pytest.raises(KeyError, match="no figure 'absent'"):
        results.bench_table(doc, [results.BenchRow("absent", "x")])


def test_only_race_times_may_be_infinite():
    assert results.may_be_infinite("rrtx_vs_ompl_time_ratio")
    assert results.may_be_infinite("ompl_rrtstar_time_s") and results.may_be_infinite("rrtx_time_s")
    assert not results.may_be_infinite("pdi_sm_f32_vs_numpy")
    assert not results.may_be_infinite("tick_median_ms")
    row = results.BenchRow("rrtx_vs_ompl_time_ratio", "race", ">= 2", "{:.1f}x")
    assert (
        row.format(math.inf).startswith("inf (a planner did not reach")
        and row.format(2.5) == "2.5x"
    )
    assert results.BenchRow("tick_median_ms", "t").format(math.inf) == "inf"


def test_bench_header_names_the_run_and_flags_a_loaded_machine():
    meta = {"runs": 5, "command": "hrnav bench --runs 5", "commit": "abc1234", "date": "d"}
    idle = dict(meta, machine="x86_64, 2 cores, cpu", load_average=[[0.3, 1.1], [0.5, 0.9]])
    text = results.bench_header({"bench_meta": idle})
    assert "the median of 5 runs of `hrnav bench --runs 5`, commit abc1234, d" in text
    assert "load average 0.3-1.1" in text and "loaded machine" not in text
    busy = dict(idle, load_average=[[0.3, 2.5]])
    assert "**Measured on a loaded machine** (load average above its 2 cores)" in (
        results.bench_header({"bench_meta": busy})
    )
    assert "load not recorded" in results.bench_header({"bench_meta": dict(meta)})
    quiet = dict(idle, steal_share=[0.001, None, 0.004], other_cpu_share=[0.02, 0.04])
    text = results.bench_header({"bench_meta": quiet})
    assert "other processes used 4 % of the cores at most" in text
    assert "the host took 0.4 % of their running time (steal)" in text
    assert "contended host" not in text and "loaded machine" not in text
    # the measured share decides, not the load average (which counts the benchmark itself)
    own_load = dict(quiet, load_average=[[1.6, 2.1]])
    assert "loaded machine" not in results.bench_header({"bench_meta": own_load})
    shared = dict(quiet, other_cpu_share=[0.02, 0.35])
    assert "**Measured on a loaded machine** (other processes used more than 10 % of the" in (
        results.bench_header({"bench_meta": shared})
    )
    stolen = dict(idle, steal_share=[0.01, 0.3])
    assert "**Measured on a contended host** (more than 5 % of the running time stolen)" in (
        results.bench_header({"bench_meta": stolen})
    )


def test_host_state_from_proc_stat_by_hand(tmp_path, monkeypatch):
    """``cpu_times`` reads steal and the busy time (user + nice + system + irq + softirq;
    idle, iowait and steal left out) from ``/proc/stat``'s first line. Between the two
    readings below 30 ticks were stolen and 265 run: ``steal_share`` is 30 / 295. At 100
    ticks a second those 265 are 2.65 CPU seconds; a run that took 1.0 of them over 1 s of a
    2-core machine leaves the other processes (2.65 - 1.0) / 2 of the cores."""
    lines = [
        "cpu  100 10 40 900 5 2 3 20 0 0\ncpu0 1 2 3\n",
        "cpu  300 10 100 1500 9 4 6 50 0 0\ncpu0 1 2 3\n",
    ]
    real_open = open

    def fake_open(path, *a, **k):
        if path == "/proc/stat":
            p = tmp_path / "stat"
            p.write_text(lines.pop(0))
            return real_open(p, *a, **k)
        return real_open(path, *a, **k)

    monkeypatch.setattr("builtins.open", fake_open)
    monkeypatch.setattr(bench_runs.os, "sysconf", lambda name: 100)
    before, after = bench_runs.cpu_times(), bench_runs.cpu_times()
    assert before == (20, 155) and after == (50, 420)  # 100+10+40+2+3, 300+10+100+4+6
    assert bench_runs.steal_share(before, after) == pytest.approx(30 / 295)
    assert bench_runs.steal_share(None, after) is None
    assert bench_runs.steal_share(after, after) is None  # no time passed
    share = bench_runs.other_cpu_share(before, after, own_s=1.0, wall_s=1.0, cores=2)
    assert share == pytest.approx((2.65 - 1.0) / 2)
    assert bench_runs.other_cpu_share(before, after, own_s=5.0, wall_s=1.0, cores=2) == 0.0
    assert bench_runs.other_cpu_share(None, after, 1.0, 1.0) is None


def test_host_speed_is_the_median_of_each_workload_by_hand():
    """With a clock that advances by hand, each repeat's sort takes 1, 3, 2 ms and its loop
    40, 10, 20 ms (the clock is read before and after each workload, in that order): the
    medians are 2 and 20 ms, whatever the order of the repeats."""
    steps = [0.001, 0.040, 0.003, 0.010, 0.002, 0.020]
    ticks, now = [], 0.0
    for dt in steps:
        ticks += [now, now + dt]
        now += dt + 0.5  # time between the workloads does not count
    clock = iter(ticks).__next__
    sort_ms, loop_ms = bench_runs.host_speed(repeats=3, clock=clock)
    assert sort_ms == pytest.approx(2.0) and loop_ms == pytest.approx(20.0)
    with pytest.raises(ValueError, match="repeats must be >= 1, got 0"):
        bench_runs.host_speed(repeats=0)


def test_bench_header_gives_the_host_speed_and_flags_a_change():
    meta = {"runs": 2, "machine": "x86_64, 2 cores, cpu", "load_average": [[0.3, 1.1]]}
    steady = dict(meta, host_sort_ms=[[5.04, 5.5], [5.2, 5.3]], host_loop_ms=[[58, 61], [60, 59]])
    text = results.bench_header({"bench_meta": steady})
    assert "a NumPy sort of a million floats took 5.0-5.5 ms" in text
    assert "a Python loop of a million additions 58-61 ms" in text
    assert "speed changed" not in text
    # the loop's slowest reading is 2.1x its fastest (the sort's 1.1x): the larger decides
    changed = dict(steady, host_loop_ms=[[58, 122], [60, 59]])
    assert (
        "**The host's speed changed during the runs** (a reference workload's time ranged "
        "2.1x)" in results.bench_header({"bench_meta": changed})
    )
    # a document from before the host's speed was recorded says nothing of it
    assert "reference workloads" not in results.bench_header({"bench_meta": meta})


def test_host_check_writes_a_row_per_process_resumes_and_correlates(tmp_path):
    """Each process's row is on disk once it ends, a second call reads them back and runs only
    the missing ones, and the summary's correlations are NumPy's of the tick's median with
    each workload's mean reading: here the sort's tracks the tick exactly (1.00) and the
    loop's runs against it (-1.00)."""
    calls = []

    def once(quick):
        k = len(calls)
        calls.append(quick)
        return {"sort_ms": [5.0 + k, 5.0 + k], "loop_ms": [30.0 - k, 30.0 - k],
                "tick_ms_median": 14.0 + 3 * k, "tick_ms_p95": 20.0 + 3 * k}  # fmt: skip

    path = tmp_path / "host.jsonl"
    first = bench_runs.host_check(path, runs=2, quick=True, once=once, fresh_process=False)
    assert len(path.read_text().splitlines()) == 2 and calls == [True, True]
    rows = bench_runs.host_check(path, runs=3, quick=True, once=once, fresh_process=False)
    assert rows[:2] == first and len(calls) == 3 and rows[2]["tick_ms_median"] == 20.0
    text = bench_runs.host_check_markdown(rows)
    assert "| 3 | 7.0 / 7.0 | 28 / 28 | 20.0 | 26.0 |" in text
    assert "correlates 1.00 with the sort's mean reading and -1.00 with the loop's" in text
    assert "spanned the sort's 5.0-7.0 ms (1.40x) and the loop's 28.0-30.0 ms (1.07x)" in text
    assert "the tick's median 14.0-20.0 ms" in text
    assert "undefined" in bench_runs.host_check_markdown(rows[:1])
    with pytest.raises(ValueError, match="runs must be >= 1, got 0"):
        bench_runs.host_check(path, runs=0, once=once)


def test_own_cpu_counts_a_finished_child():
    """``own_cpu_s`` counts this process and its ended children: a child that spins for
    about 0.3 s of CPU adds about that much."""
    import subprocess
    import sys

    before = bench_runs.own_cpu_s()
    spin = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3: pass"
    subprocess.run([sys.executable, "-c", spin], check=True)
    assert bench_runs.own_cpu_s() - before >= 0.28


def test_target_met():
    assert results.target_met(">= 0.5", 0.5) and not results.target_met(">= 0.5", 0.49)
    assert results.target_met("<= 15", 15.0) and results.target_met("== 0", 0)
    with pytest.raises(ValueError, match="target must start with one of"):
        results.target_met("> 3", 4)


def test_committed_bench_json_has_every_table_figure():
    doc = json.loads((ROOT / "docs/results/bench.json").read_text())
    for row in results.BENCH_TABLE:
        if not results.measured_by(doc, row):
            continue  # rendered "not measured": the file predates the figure
        assert row.key in doc["figures"], row.key
        median = doc["figures"][row.key]["median"]
        assert math.isfinite(median) or results.may_be_infinite(row.key), (row.key, median)
        assert not math.isnan(median), row.key
    for key in ("command", "commit", "date", "machine", "runs", "load_average"):
        assert key in doc, key


def test_runs_of_inverts_aggregate():
    runs = [
        {"ratio": 30.0, "times": [1.0, 2.0], "machine": "cpu", "quick": False},
        {"ratio": 40.0, "times": [1.5], "machine": "cpu", "quick": False, "late": 2.0},
    ]
    doc = bench_runs.aggregate(runs, {"commit": "abc", "load_average": [[1, 1], [1, 1]]})
    assert bench_runs.runs_of(doc) == runs
    doc["figures"]["ratio"]["runs"].pop()
    with pytest.raises(ValueError, match="figure 'ratio' has 1 runs, the document says 2"):
        bench_runs.runs_of(doc)


def test_bench_resumes_an_interrupted_file_at_the_same_commit(tmp_path, monkeypatch):
    calls = []

    def once(quick, soak_s, soak_plot, soak_json):
        calls.append(quick)
        assert soak_s == (0.0 if quick else 600.0)  # the sizes' defaults
        assert soak_plot is None and soak_json is None
        # a run names its machine as the document does (engine_bench.run's "machine")
        return {"ratio": 10.0 * len(calls), "machine": engine_bench.machine(), "quick": quick}

    speeds = iter(range(1, 100))  # the host's speed readings, in the order they are taken
    monkeypatch.setattr(bench_runs, "host_speed", lambda: (next(speeds), 10.0 * next(speeds)))
    monkeypatch.setattr(bench_runs, "current_commit", lambda: "abc1234")
    path = tmp_path / "bench.json"
    kw = dict(json_path=path, once=once, fresh_process=False)
    bench_runs.run(2, **kw)  # "interrupted" after two of five runs
    assert json.loads(path.read_text())["figures"]["ratio"]["runs"] == [10.0, 20.0]
    doc = bench_runs.run(5, resume=True, **kw)
    assert len(calls) == 5 and doc["runs"] == 5 and len(doc["load_average"]) == 5
    assert len(doc["steal_share"]) == len(doc["other_cpu_share"]) == 5  # carried over
    # each run's readings before and after it: (1, 20) then (3, 40) for the first, and so on
    assert doc["host_sort_ms"] == [[1, 3], [5, 7], [9, 11], [13, 15], [17, 19]]
    assert doc["host_loop_ms"] == [[20, 40], [60, 80], [100, 120], [140, 160], [180, 200]]
    assert doc["figures"]["ratio"]["runs"] == [10.0, 20.0, 30.0, 40.0, 50.0]
    assert set(doc["figures"]) == {"ratio"} and doc["soak_s"] == 600.0
    assert json.loads(path.read_text()) == json.loads(json.dumps(doc))
    bench_runs.run(5, resume=True, **kw)  # complete: nothing more to run
    assert len(calls) == 5
    with pytest.raises(bench_runs.ResumeError, match="holds 5 runs already, more than 3"):
        bench_runs.run(3, resume=True, **kw)
    with pytest.raises(bench_runs.ResumeError, match="its quick is False, this run's is True"):
        bench_runs.run(6, quick=True, resume=True, **kw)
    monkeypatch.setattr(bench_runs, "current_commit", lambda: "def5678")
    with pytest.raises(bench_runs.ResumeError, match="its commit is 'abc1234'"):
        bench_runs.run(6, resume=True, **kw)
    monkeypatch.setattr(bench_runs, "current_commit", lambda: "abc1234-dirty")
    with pytest.raises(bench_runs.ResumeError, match="does not pin the code measured"):
        bench_runs.run(6, resume=True, json_path=tmp_path / "new.json", once=once)


def test_reactive_ade_table_hand_worked():
    doc = {
        "window_s": 30.0,
        "scenes": [{"scene": "s", "people": 3, "ticks": 10, "ade": 0.2, "p95": 0.5, "fde": 0.25}],
    }
    text = benchmark.ade_markdown(doc)
    assert "over the first 30 s of each scene" in text
    assert text.endswith("| s | 3 | 10 | 0.200 | 0.500 | 0.250 |\n")
    doc["window_s"] = None
    assert "over the whole recording of each scene" in benchmark.ade_markdown(doc)


def test_pedestrian_ade_writes_the_figures_its_table_is_rendered_from(tmp_path, capsys):
    out = tmp_path / "ade.md"
    argv = ["benchmark", "--scenes", "sidewalk", "--pedestrian-ade", str(out)]
    assert cli.main([*argv, "--ade-window", "2"]) == 0
    doc = json.loads(out.with_suffix(".json").read_text())
    assert [r["scene"] for r in doc["scenes"]] == ["sidewalk"] and doc["window_s"] == 2.0
    assert out.read_text() == benchmark.ade_markdown(doc)
    assert all(math.isfinite(doc["scenes"][0][k]) for k in ("ade", "p95", "fde"))


def test_a_row_shows_only_figures_measured_since_its_commit():
    # 02bf61b (bench.json's measurement) predates the fair race of 8e2b171, not the layout e5685da
    row = results.BenchRow("r", "a ratio", ">= 1", "{:.1f}x", since="8e2b171")
    doc = bench_runs.aggregate([{"r": 10.4}], {"commit": "02bf61b"})
    assert not results.measured_by(doc, row)
    assert results.bench_table(doc, [row]).splitlines()[2] == (
        "| a ratio (`r`) | not measured: bench.json predates commit 8e2b171 |  | >= 1 |"
    )
    later = results.BenchRow("r", "a ratio", ">= 1", "{:.1f}x", since="e5685da")
    assert results.measured_by(doc, later)
    assert "**10.4x**" in results.bench_table(doc, [later])
    assert results.measured_by(doc, results.BenchRow("r", "a ratio"))  # no since: always
    with pytest.raises(ValueError, match="cannot tell whether bench.json's commit 'nope'"):
        results.measured_by(dict(doc, commit="nope"), row)


def test_ethucy_table_hand_worked():
    def scene(ade):
        return {
            "ade_fde": {m: [ade, 2 * ade] for m in ("SM", "GMR", "GMM", "CV", "linear")},
            "nll": {m: [1.0, 2.0, 3.0] for m in ("SM", "GMR", "GMM", "CV")},
            "kde_nll": {m: -0.5 for m in ("SM", "GMR", "GMM", "CV")},
        }

    keys = ("avg", "eth", "hotel", "univ", "zara1", "zara2")
    anchors = {
        "linear (Social GAN paper)": dict.fromkeys(keys, "0.79 / 1.59"),
        "Trajectron++ most likely": dict.fromkeys(keys, "–"),
        "Trajectron++ (dynamics integration) KDE NLL, nats": dict.fromkeys(keys, "-1.39"),
    }
    res = {"scenes": {"hotel": scene(0.25), "eth": scene(1.0)}, "average": scene(0.625)}
    res["anchors"] = anchors
    lines = results.ethucy_table(res).splitlines()
    assert lines[0].startswith("| model | average of 2 scenes: ADE / FDE [m]")
    assert "| hotel: ADE / FDE [m], NLL, KDE NLL [nats] |" in lines[0]
    assert lines[2] == "| SM | 0.62 / 1.25, 2.00, -0.50 | 0.25 / 0.50, 2.00, -0.50 |"
    assert lines[6] == "| linear | 0.62 / 1.25, –, – | 0.25 / 0.50, –, – |"
    pub = "KDE -1.39 (five scenes) | linear 0.79 / 1.59; Trajectron++ –, KDE -1.39 |"
    assert lines[7].endswith(pub)
    res["scenes"].update({s: scene(0.5) for s in ("univ", "zara1", "zara2")})
    assert results.ethucy_table(res).startswith("| model | average: ADE")


def test_the_commit_is_dirty_for_code_changes_only(tmp_path):
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "docs" / "results").mkdir(parents=True)
    (tmp_path / "docs" / "results" / "bench.json").write_text("{}\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "one")
    clean = bench_runs.current_commit(tmp_path)
    assert len(clean) >= 7 and not clean.endswith("-dirty")
    # the benchmark rewriting its own results file leaves the measured code clean
    (tmp_path / "docs" / "results" / "bench.json").write_text('{"runs": 1}\n')
    assert bench_runs.current_commit(tmp_path) == clean
    (tmp_path / "code.py").write_text("x = 2\n")
    assert bench_runs.current_commit(tmp_path) == clean + "-dirty"


def test_hrnav_bench_scaling_writes_the_rows_the_table_is_rendered_from(monkeypatch, capsys):
    row = {"people": 5, "target_nodes": 3000, "nodes": 3000, "edges": 56866}
    row.update(recosted_median=39186.0, median_ms=16.2, p95_ms=22.0)
    row.update(cpu_median_ms=20.5, engine_median_ms=6.4)
    seen = {}

    def fake(path=None, **kw):
        seen["path"] = path
        return [row]

    monkeypatch.setattr(cli.planner_bench, "tick_scaling", fake)
    assert cli.main(["bench", "--scaling", "rows.jsonl"]) == 0
    assert seen["path"] == "rows.jsonl"
    out = capsys.readouterr().out
    assert out == cli.planner_bench.scaling_markdown([row])
    assert "| 5 | 3,000 | 56,866 | 39,186 | 16.2 | 22.0 | 20.5 | 6.4 |" in out
