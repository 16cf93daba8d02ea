"""``hrnav benchmark`` end to end: the CI benchmark, a kill and a resume, bad input."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from planner.app import benchmark as bm
from planner.app import cli
from planner.sim.pedestrians import reactive_ade
from planner.sim.planners import PLANNER_NAMES

HRNAV = [sys.executable, "-c", "import sys; from planner.app.cli import main; sys.exit(main())"]


def run_cli(capsys, *argv):
    try:
        rc = cli.main(list(argv))
    except SystemExit as e:
        rc = e.code
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize(
    "argv, reason",
    [
        (["--scenes", "mall"], "--scenes must be among biwi-hotel, biwi-eth"),
        (["--planners", "astar"], "--planners must be among rrtx-length, rrtx-sm"),
        (["--pedestrians", "ghosts"], "--pedestrians must be among replay, reactive; got 'ghosts'"),
        (["--pairs", "0"], "--pairs must be >= 1"),
        (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler 'tcp://127.0.0.1:9' does not answer"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(capsys, tmp_path, argv, reason):
    out = tmp_path / "out"
    base = ["benchmark", "--scenes", "sidewalk", "--planners", "orca", "--out", str(out)]
    rc, _, err = run_cli(capsys, *base, *argv)
    assert rc == 2
    assert err.startswith("hrnav benchmark: error: ") and reason in err, err
    assert err.count("\n") == 1
    assert not out.exists()


def test_a_data_folder_without_the_scene(capsys, tmp_path):
    (tmp_path / "data" / "seq_hotel").mkdir(parents=True)  # BIWI alone, and empty
    out = tmp_path / "out"
    rc, _, err = run_cli(
        capsys,
        "benchmark",
        "--scenes",
        "ucy-zara01",
        "--data-dir",
        str(tmp_path / "data"),
        "--out",
        str(out),
    )
    assert rc == 2 and err.count("\n") == 1
    assert "--data-dir holds no ucy-zara01" in err and "obsmat.txt" in err
    assert not out.exists()


def test_pedestrian_ade_writes_the_table_and_runs_nothing(capsys, tmp_path):
    # the table's row is reactive_ade of the scene over the window, formatted; no benchmark
    path = tmp_path / "docs" / "ade.md"
    argv = ["benchmark", "--scenes", "sidewalk", "--pedestrian-ade", str(path)]
    rc, out, _ = run_cli(capsys, *argv, "--ade-window", "3", "--out", str(tmp_path / "out"))
    assert rc == 0 and path.read_text() == out
    scene = bm.load_scene("sidewalk", None)
    want = reactive_ade(scene, scene.crowd.t_first, scene.crowd.t_first + 3.0)
    row = [line for line in out.splitlines() if line.startswith("| sidewalk |")]
    assert row == [
        f"| sidewalk | {want['people']} | {want['ticks']} | {want['ade']:.3f} | "
        f"{want['p95']:.3f} | {want['fde']:.3f} |"
    ]
    assert want["ticks"] == 31 and want["people"] > 0
    assert not (tmp_path / "out").exists()
    rc, _, err = run_cli(capsys, *argv[:2], "mall", *argv[3:])
    assert rc == 2 and "--scenes must be among" in err and err.count("\n") == 1


@pytest.mark.slow
def test_ci_benchmark(tmp_path, data_root, ucy_dir):
    # one recorded scene (UCY, with its static obstacles), both pedestrian modes, every
    # planner, one pair, on one worker: sized for CI (Dask with two workers is tested in
    # test_benchmark.py, the other scenes' loading in tests/planner/sim/test_scenes.py)
    out = tmp_path / "bench"
    argv = [
        "benchmark", "--scenes", "ucy-zara01", "--pairs", "1", "--time-limit", "2",
        "--nodes", "150", "--workers", "1", "--data-dir", str(data_root), "--out", str(out),
        "--quiet",
    ]  # fmt: skip
    assert cli.main(argv) == 0
    with open(out / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == bm.CSV_COLUMNS
        rows = list(reader)
    assert len(rows) == 1 * 2 * len(PLANNER_NAMES)
    assert {r["planner"] for r in rows} == set(PLANNER_NAMES)
    for r in rows:
        assert r["outcome"] in ("goal", "time_limit", "collision"), (r["planner"], r["error"])
        assert r["error"] == ""
        # every column filled (somebody comes near in every scenario, so the distances and
        # intrusions are defined), time_to_goal exactly when the goal was reached
        for c in set(bm.CSV_COLUMNS) - {"error", "time_to_goal"}:
            assert r[c] != "", (r["planner"], c)
        assert (r["time_to_goal"] != "") == (r["success"] == "True")
    assert (out / "summary.md").read_text() == bm.summarize(bm.read_results(out / "results.csv"))
    assert (out / "figures" / "ucy-zara01_metrics.png").stat().st_size > 10_000
    assert (out / "figures" / "ucy-zara01_trajectories.png").stat().st_size > 10_000


def _rows(path):
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_killed_benchmark_resumes_losing_no_finished_run(tmp_path):
    out = tmp_path / "bench"
    argv = [
        "benchmark", "--scenes", "sidewalk", "--planners", "orca,social-force,rrtx-length",
        "--pedestrians", "replay,reactive", "--pairs", "4", "--time-limit", "3", "--nodes",
        "150", "--workers", "2", "--no-figures", "--out", str(out),
    ]  # fmt: skip
    env = dict(os.environ)
    proc = subprocess.Popen(
        HRNAV + argv, env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 300
        while len(_rows(out / "results.csv")) < 5:
            assert proc.poll() is None, "the benchmark ended before it was killed"
            assert time.monotonic() < deadline, "no rows written in 300 s"
            time.sleep(0.2)
    finally:
        # the whole process group: the client and its local cluster's workers
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    before = (out / "results.csv").read_text()
    done = [r for r in _rows(out / "results.csv")]
    assert 5 <= len(done) < 24
    subprocess.run(HRNAV + argv, env=env, check=True, capture_output=True)
    after = (out / "results.csv").read_text()
    rows = _rows(out / "results.csv")
    # every finished run kept as it was, nothing run twice, nothing missing
    complete = before[: before.rfind("\n") + 1]
    assert after.startswith(complete)
    keys = [bm.row_key(bm.read_results(out / "results.csv")[i]) for i in range(len(rows))]
    assert len(keys) == len(set(keys)) == 1 * 2 * 3 * 4
    failed = [(bm.row_key(r), r["error"]) for r in rows if r["error"] != ""]
    assert not failed, f"runs that failed after the resume: {failed}"
