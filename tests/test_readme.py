"""The README's `hrnav` and Python examples, extracted and run, so the README cannot rot.

Every line of a ```bash block that starts with ``hrnav`` is run in a temporary folder, with
``$HRDANGER_DATA`` from the environment and the options written after ``# test:`` appended (the
last value of an option wins in argparse), which keeps long commands short in the suite. The
examples that do not name ``$HRDANGER_DATA`` run with it unset: they must work without a
dataset, and they run (not skip) whether or not one is there. The ```python blocks run as
written, each in a namespace of its own, and the values they compute are checked.
"""

from __future__ import annotations

import os
import pathlib
import re
import shlex
import shutil
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def readme_examples() -> list[str]:
    text = README.read_text()
    lines = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        lines += [ln.strip() for ln in block.splitlines() if ln.strip().startswith("hrnav")]
    return lines


def _command(line: str) -> list[str]:
    cmd, _, comment = line.partition("#")
    extra = comment.split("test:", 1)[1] if "test:" in comment else ""
    return shlex.split(cmd) + shlex.split(extra)


def test_readme_has_examples_of_every_command():
    commands = {shlex.split(ln)[1] for ln in readme_examples()}
    assert {"simulate", "experiment", "fit", "evaluate", "bench"} <= commands


def test_quick_start_holds_two_commands_and_ci_runs_the_test_one():
    text = README.read_text()
    quick = text.split("## Quick start", 1)[1].split("##", 1)[0]
    block = re.findall(r"```bash\n(.*?)```", quick, flags=re.S)[0]
    cmds = [ln.split("#")[0].strip() for ln in block.splitlines() if ln.strip()]
    assert len(cmds) == 2
    assert cmds[1] in (ROOT / ".ci" / "run").read_text()


def test_some_examples_need_no_dataset():
    free = [ln for ln in readme_examples() if "$HRDANGER_DATA" not in ln]
    assert {shlex.split(ln)[1] for ln in free} >= {"simulate", "bench"}


@pytest.mark.slow
@pytest.mark.parametrize("line", readme_examples())
def test_readme_example_runs(line, tmp_path, request):
    argv = _command(line)
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    if "$HRDANGER_DATA" in line:
        data_root = str(request.getfixturevalue("data_root"))
        env["HRDANGER_DATA"] = data_root
        argv = [a.replace("$HRDANGER_DATA", data_root) for a in argv]
    else:
        env.pop("HRDANGER_DATA", None)  # dataset-free: prove it
    argv = [os.path.expandvars(a) for a in argv]
    exe = shutil.which("hrnav") or str(pathlib.Path(sys.executable).with_name("hrnav"))
    out = subprocess.run(
        [exe, *argv[1:]], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, f"{line}\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    if argv[1] == "simulate":
        out_dir = tmp_path / argv[argv.index("--out") + 1] if "--out" in argv else None
        out_dir = out_dir or tmp_path / "out" / "simulate"
        assert (out_dir / "metrics.json").exists() and (out_dir / "trajectory.csv").exists()
        if "save" in argv:
            assert (out_dir / "recording.rrd").stat().st_size > 0


def _python_block(marker: str) -> dict:
    """Run the README's first Python block containing ``marker``; returns its names."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    code = next(b for b in blocks if marker in b)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    return scope


@pytest.mark.slow  # compiles the engine's kernels and EM (about 15 s)
def test_readme_engine_example_runs():
    """The five-minute API example runs as written (no name left for the reader to define),
    and its values are what its comments say."""
    s = _python_block("hd.fit_gmm(")
    pdi, cost = np.asarray(s["pdi"]), np.asarray(s["cost"])
    length = np.linalg.norm(np.asarray(s["ends"]) - np.asarray(s["starts"]), axis=1)
    assert np.all(pdi >= 0) and np.count_nonzero(pdi) > 100
    np.testing.assert_allclose(cost, length * (1 + pdi), rtol=1e-6)  # |b - a| (1 + PDI)
    fit = s["fit"]
    assert np.shape(fit.gmm.means) == (6, 3)  # the features' dimension, K = 6
    assert np.isfinite(float(fit.log_likelihood))
    assert 0.0 <= float(s["hd"].danger_index(s["sm"], s["q"], eps=0.25)) <= 1.0


def test_readme_planner_example_runs():
    """The RRTX example runs as written: a plan from the robot, moved 0.1 s on, to the goal."""
    s = _python_block("RRTX(space")
    path = s["rrtx"].path()
    assert path.shape[1] == 3 and path.shape[0] >= 2
    np.testing.assert_allclose(path[0], s["rrtx"].robot_state)
    np.testing.assert_allclose(path[-1, :2], (-2.8, -3.0))
    assert np.all(np.diff(path[:, 2]) >= 0)  # forward in time


@pytest.mark.slow
def test_readme_navigator_example_runs():
    """The Python example of the navigator runs as written, and does what it says."""
    scope = _python_block("Navigator(")
    nav, robot = scope["nav"], scope["robot"]
    assert nav.reached and np.allclose(nav.goal, (1, 9))  # both new goals handed over, reached
    assert np.linalg.norm(robot - (1, 9)) <= nav.goal_tolerance
    assert scope["plan"].shape[1] == 3
