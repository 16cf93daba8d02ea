"""``hrnav``: help, exit codes and one-line messages on bad input, and short runs end to end."""

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from planner.app import cli
from planner.sim import scenes
from planner.sim.metrics import METRIC_NAMES
from planner.sim.pedestrians import ReplayPedestrians


def run_cli(capsys, *argv):
    try:
        rc = cli.main(list(argv))
    except SystemExit as e:  # argparse's own exits (--help, parse errors)
        rc = e.code
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["simulate", "--help"],
        ["experiment", "--help"],
        ["bench", "--help"],
        ["benchmark", "--help"],
    ],
)
def test_help(capsys, argv):
    rc, out, _ = run_cli(capsys, *argv)
    assert rc == 0 and "usage:" in out


@pytest.mark.parametrize(
    "argv, reason",
    [
        (["simulate", "--start", "abc"], "--start: expected X,Y"),
        (["simulate", "--goal", "1,2,3"], "--goal: expected X,Y"),
        (["simulate", "--t0", "nan"], "--t0: expected a finite number"),
        (["simulate", "--time-limit", "-1"], "--time-limit: expected a positive number"),
        (["simulate", "--seed", "x"], "--seed: expected an integer"),
        (["simulate", "--start", "-0.9,-5.1"], "--start (-0.9, -5.1) is inside a static obstacle"),
        (["simulate", "--goal", "30,0"], "--goal (30, 0) is outside the map"),
        (["simulate", "--cost", "fast"], "--cost must be one of danger, length"),
        (
            ["simulate", "--model", "lstm"],
            "--model must be one of sm, gmr, gmm, gmm-line, gmm-box, sm-timed",
        ),
        (["simulate", "--sampling", "time"], "--sampling must be one of spacetime, spatial"),
        (["simulate", "--rerun", "web"], "--rerun must be one of off, save, spawn, serve"),
        (["simulate", "--scene", "mall"], "--scene must be one of sidewalk, biwi-hotel"),
        (["simulate", "--t0", "1e6"], "--t0 must be a time in"),
        (["simulate", "--time-limit", "1000"], "--time-limit 1000 s is longer than the"),
        (["simulate", "--data-dir", "x"], "--data-dir is only for the recorded scenes"),
        (["simulate", "--latency", "soon"], "--latency: expected measured or a number"),
        (["simulate", "--latency", "-0.1"], "--latency: expected measured or a number"),
        (["simulate", "--goal", "1,1", "--goal", "30,0"], "--goal (30, 0) is outside the map"),
        (["simulate", "--planner", "astar"], "--planner must be one of rrtx, rrtx-cv"),
        (["simulate", "--pedestrians", "ghosts"], "--pedestrians must be one of replay, reactive"),
        (
            ["simulate", "--planner", "orca", "--discover-obstacles"],
            "--discover-obstacles needs an RRTX planner (rrtx, rrtx-cv); got planner 'orca'",
        ),
        (["experiment", "--costs", "length,fast"], "--costs must be a subset"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_one_line_and_status_2(capsys, tmp_path, argv, reason):
    rc, out, err = run_cli(
        capsys, *argv, *(["--out", str(tmp_path)] if argv[0] == "simulate" else [])
    )
    assert rc == 2
    assert reason in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "metrics.json").exists()


def test_missing_data_dir(capsys, tmp_path):
    rc, _, err = run_cli(
        capsys, "simulate", "--scene", "biwi-hotel", "--data-dir", str(tmp_path / "none")
    )
    assert rc == 2 and "none' does not exist" in err and len(err.splitlines()) == 1
    rc, _, err = run_cli(capsys, "experiment", "--data-dir", str(tmp_path / "none"))
    assert rc == 2 and "none' does not exist" in err
    # an existing folder without the dataset: the missing file is named
    rc, _, err = run_cli(capsys, "simulate", "--scene", "biwi-hotel", "--data-dir", str(tmp_path))
    assert rc == 2 and "seq_hotel/obsmat.txt is missing" in err and len(err.splitlines()) == 1


def test_fit_and_evaluate_hand_their_options_to_the_data_layer(capsys):
    # their own parsers answer (argparse's REMAINDER would drop a leading option otherwise)
    for name in ("fit", "evaluate"):
        rc, out, _ = run_cli(capsys, name, "--help")
        assert rc == 0 and f"hrdanger.datasets.{name}" in out and "--data-dir" in out
        rc, _, err = run_cli(capsys, name, "--no-such-option")
        assert rc == 2 and "--no-such-option" in err
        # --benchmark eth-ucy: the leave-one-out benchmark's fit / evaluate
        rc, out, _ = run_cli(capsys, name, "--benchmark", "eth-ucy", "--help")
        assert rc == 0 and f"hrnav {name} --benchmark eth-ucy" in out and "--scenes" in out
        rc, _, err = run_cli(capsys, name, "--benchmark", "eth-ucx")
        assert rc == 2 and "--benchmark must be eth-ucy; got 'eth-ucx'" in err
        rc, _, err = run_cli(capsys, name, "--benchmark=eth-ucy", "--scenes", "hotel,zara3")
        assert rc == 2 and "--scenes must be a comma list" in err and "'hotel,zara3'" in err


def read_trajectory(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "x", "y", "vx", "vy", "goal"]
    return np.array(rows[1:], dtype=float)


@pytest.mark.biwi
def test_simulate_biwi_replay_end_to_end(capsys, tmp_path, biwi_dir):
    from rerun.chunk import RrdReader

    out = tmp_path / "run"
    argv = ["simulate", "--scene", "biwi-hotel", "--data-dir", str(biwi_dir), "--t0", "30"]
    argv += ["--time-limit", "3", "--nodes", "400", "--cost", "length", "--rerun", "save"]
    rc, stdout, _ = run_cli(capsys, *argv, "--out", str(out))
    assert rc == 0, stdout
    traj = read_trajectory(out / "trajectory.csv")
    np.testing.assert_allclose(traj[:, 0], 0.1 * np.arange(len(traj)), atol=1e-9)
    assert traj[-1, 0] <= 3.0 + 1e-9
    scene = scenes.biwi_hotel(biwi_dir)
    np.testing.assert_allclose(traj[0, 1:3], scene.start)  # dataset world frame
    speed = np.linalg.norm(np.diff(traj[:, 1:3], axis=0), axis=1) / 0.1
    # the file holds positions to 1e-6 m: a step between two rounded positions is off by at
    # most sqrt(2) 1e-6 m, 1.5e-5 m/s over a tick (the retimed robot drives at v_max itself)
    assert speed.max() <= 2.0 + 1.5e-5
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(METRIC_NAMES) <= set(metrics)
    assert "tick_ms_median" in stdout
    schema = RrdReader(out / "recording.rrd").store().schema()
    assert "/world/robot" in schema.entity_paths()


@pytest.mark.slow
def test_default_run_needs_no_arguments_and_no_dataset(tmp_path):
    # The README's quick start, as a user runs it: `hrnav` with no arguments, no HRDANGER_DATA.
    env = {k: v for k, v in os.environ.items() if k != "HRDANGER_DATA"}
    proc = subprocess.run(
        [sys.executable, "-m", "planner.app.cli"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "min_clearance_center" in proc.stdout
    metrics = json.loads((tmp_path / "out" / "simulate" / "metrics.json").read_text())
    assert metrics["scene"] == "sidewalk" and metrics["cost"] == "danger"
    assert metrics["outcome"] == "goal"
    # every kernel compiled before the robot started: none in a tick, the first included
    assert metrics["tick_compiles"] == 0
    traj = read_trajectory(tmp_path / "out" / "simulate" / "trajectory.csv")
    assert 5.0 <= traj[-1, 0] <= 20.0


def test_a_missing_optional_extra_is_named(capsys, monkeypatch, tmp_path):
    # `pip install hrdanger` has no viewer: --rerun says which extra installs it
    monkeypatch.setitem(sys.modules, "rerun", None)  # `import rerun` now fails
    rc, _, err = run_cli(
        capsys, "simulate", "--rerun", "save", "--nodes", "50", "--out", str(tmp_path), "--quiet"
    )
    assert rc == 2 and len(err.splitlines()) == 1
    assert "pip install 'hrdanger[viewer]'" in err
    assert not (tmp_path / "metrics.json").exists()


def hrnav(tmp_path, *argv, env=None):
    """``hrnav`` in a fresh process (its own JAX, its own random state)."""
    proc = subprocess.run(
        [sys.executable, "-m", "planner.app.cli", *argv, "--quiet"],
        cwd=tmp_path,
        env=env or dict(os.environ),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]


@pytest.mark.parametrize("extra", [[], ["--latency", "0.3"]], ids=["no-latency", "fixed"])
def test_the_same_command_twice_writes_the_same_trajectory(tmp_path, extra):
    # reproducible: fresh processes, same seed -> identical files (a fixed latency too; with
    # --latency measured the plan switches follow the machine's timing)
    argv = ["simulate", "--cost", "length", "--nodes", "500", "--time-limit", "4", *extra]
    for name in ("a", "b"):
        hrnav(tmp_path, *argv, "--out", name)
    a = (tmp_path / "a" / "trajectory.csv").read_bytes()
    assert a == (tmp_path / "b" / "trajectory.csv").read_bytes()
    assert len(a.splitlines()) > 30


@pytest.mark.slow
def test_the_same_danger_run_twice_writes_the_same_trajectory(tmp_path):
    argv = ["simulate", "--nodes", "600", "--time-limit", "5"]
    for name in ("a", "b"):
        hrnav(tmp_path, *argv, "--out", name)
    a = (tmp_path / "a" / "trajectory.csv").read_bytes()
    assert a == (tmp_path / "b" / "trajectory.csv").read_bytes()


def test_goals_patrol_and_long_run_metrics_from_the_command_line(capsys, tmp_path):
    argv = ["simulate", "--cost", "length", "--nodes", "500", "--start", "3,-9"]
    argv += ["--goal", "3,-6", "--goal", "1.5,-8", "--patrol", "--time-limit", "12"]
    rc, stdout, _ = run_cli(capsys, *argv, "--out", str(tmp_path))
    assert rc == 0, stdout
    traj = read_trajectory(tmp_path / "trajectory.csv")
    assert set(traj[:, 5].astype(int).tolist()) == {0, 1}  # the goal column
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["goals"] == [[3.0, -6.0], [1.5, -8.0]] and metrics["patrol"] is True
    assert metrics["goals_reached"] >= 2
    assert metrics["graph_nodes_max"] >= 500 and metrics["rss_mb_max"] > 0
    assert len(metrics["tick_ms_p95_per_minute"]) == 1
    assert "goals_reached" in stdout


def test_no_retime_reaches_the_navigator_and_the_metrics(capsys, tmp_path, monkeypatch):
    # the flag is the navigator's setting (recorded in metrics.json): with it off no plan of
    # the run is retimed; on (the default) the free start of the default scene retimes
    from planner import navigator as nav_mod

    built = []
    init = nav_mod.Navigator.__init__

    def spy(self, *a, **k):
        init(self, *a, **k)
        built.append(self)

    monkeypatch.setattr(nav_mod.Navigator, "__init__", spy)
    argv = ["simulate", "--cost", "length", "--nodes", "300", "--time-limit", "2"]
    for extra, want in (([], True), (["--no-retime"], False)):
        out = tmp_path / str(want)
        rc, stdout, _ = run_cli(capsys, *argv, *extra, "--out", str(out), "--quiet")
        assert rc == 0, stdout
        assert json.loads((out / "metrics.json").read_text())["retime"] is want
        nav = built[-1]
        assert nav.retime_plans is want
        assert (nav.planned_ticks > 0) is want and (nav.retimed_ticks > 0) is want


@pytest.mark.slow
@pytest.mark.biwi
def test_no_tick_compiles_when_more_people_come_into_view(tmp_path, biwi_dir):
    # Hotel from t0 = 5 s: more people come into the 4 m sensor while the robot drives (a
    # larger human bucket of the danger kernels); in a fresh process, everything the run can
    # need is compiled before the robot starts, so no tick compiles (or loads from the cache)
    argv = ["simulate", "--scene", "biwi-hotel", "--data-dir", str(biwi_dir), "--t0", "5"]
    argv += ["--start", "0,-9", "--goal", "0,3.5", "--time-limit", "6", "--nodes", "500"]
    hrnav(tmp_path, *argv, "--out", "run")
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["tick_compiles"] == 0
    # the run did see more people than at its start (the case that compiled mid-run before)
    traj = read_trajectory(tmp_path / "run" / "trajectory.csv")
    people = ReplayPedestrians(scenes.biwi_hotel(biwi_dir).crowd)
    people.reset(5.0)
    sensed = []
    for x, y in traj[:, 1:3]:
        _, poses, _ = people.state()
        sensed.append(int(np.sum(np.linalg.norm(poses[:, :2] - (x, y), axis=1) <= 4.0)))
        people.step(0.1, np.array([x, y]), np.zeros(2))
    assert max(sensed) > sensed[0]
