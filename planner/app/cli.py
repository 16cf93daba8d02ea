"""``hrnav``: the command line of the project (method §12).

- ``hrnav simulate``: one run of method §10; with no arguments the embedded synthetic sidewalk with
  the danger-aware SM cost (no dataset needed). Writes ``trajectory.csv``, ``metrics.json`` and,
  with ``--rerun save``, ``recording.rrd`` into ``--out``, and prints the metrics.
- ``hrnav experiment``: the many-scenario comparison of method §10 (:mod:`planner.app.experiment`).
- ``hrnav benchmark``: the social-navigation benchmark of method §14 (:mod:`planner.app.benchmark`).
- ``hrnav fit`` / ``hrnav evaluate``: the model fitting and evaluation of the data layer
  (:data:`DATA_COMMANDS`; their own options follow the subcommand); with ``--benchmark eth-ucy``
  the ETH/UCY leave-one-out fits and evaluation (:mod:`hrdanger.datasets.benchmark`).
- ``hrnav bench``: the benchmarks of method §13 (the engine's, the planner's, the Hotel replay's
  and the soak run of :mod:`planner.app.soak`), ``--runs N`` times with medians and ranges
  (:mod:`planner.app.bench_runs`, writing ``bench.json``).
- ``hrnav results``: re-render the README's and ``docs/results/``'s generated tables and figures
  from the data files (:mod:`planner.app.results`).

Bad input exits with status 2 and one line ``hrnav <command>: error: <reason>``. The library
names the parameter that was wrong (``cost must be one of ...``); the command line says the
option that sets it instead (``--cost must be one of ...``, :data:`OPTIONS`).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from hrdanger.datasets import benchmark as benchmark_command
from hrdanger.datasets import evaluate as evaluate_command
from hrdanger.datasets import fit as fit_command
from hrdanger.xla import use_wide_vectors
from planner.app import bench as planner_bench
from planner.app import bench_runs, benchmark, crossing_figures, experiment, patrols, results
from planner.app.jax_cache import setup_jax_cache
from planner.sim import planners, scenes, simulation, viewer
from planner.sim.pedestrians import PEDESTRIAN_MODES
from planner.sim.planners import PLANNER_NAMES

#: The data layer's commands, which parse their own options: ``main(argv) -> status``.
DATA_COMMANDS = {"fit": fit_command, "evaluate": evaluate_command}
#: Subcommands that parse their own options: the data layer's and two of the benchmark's.
DELEGATED = {**DATA_COMMANDS, "patrols": patrols, "figures": crossing_figures}

#: Optional third-party packages (imported where they are used) and the extra that installs them.
OPTIONAL_EXTRAS = {
    "rerun": "viewer",
    "matplotlib": "figures",
    "sklearn": "bench",
    "ompl": "bench",
    "pyrvo": "orca",
    "distributed": "benchmark",
}

#: Per command, the option that sets each library parameter: a library error that starts with
#: the parameter's name is reported with the option's.
OPTIONS = {
    "simulate": {
        "scene": "--scene",
        "data_dir": "--data-dir",
        "start": "--start",
        "goal": "--goal",
        "t0": "--t0",
        "time_limit": "--time-limit",
        "cost": "--cost",
        "model": "--model",
        "n_init": "--nodes",
        "sensor_radius": "--sensor-radius",
        "mode": "--rerun",
        "goals": "--goal",
        "latency": "--latency",
        "discover_obstacles": "--discover-obstacles",
        "planner": "--planner",
        "pedestrians": "--pedestrians",
        "sampling": "--sampling",
        "retime": "--no-retime",
    },
    "benchmark": {
        "scenes": "--scenes",
        "pedestrians": "--pedestrians",
        "planners": "--planners",
        "n_pairs": "--pairs",
        "n_seeds": "--seeds",
        "time_limit": "--time-limit",
        "data_dir": "--data-dir",
        "scheduler": "--scheduler",
        "workers": "--workers",
        "out": "--out",
        "sampling": "--sampling",
        "retime": "--no-retime",
    },
    "experiment": {
        "data_dir": "--data-dir",
        "n_pairs": "--pairs",
        "time_limit": "--time-limit",
        "n_init": "--nodes",
    },
}


DATA_DIR_HELP = "data folder holding biwi/, ucy/, eth-ucy/ (default: $HRDANGER_DATA)"


class CommandError(Exception):
    """Bad input found after parsing: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage block), exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _point(text: str) -> tuple[float, float]:
    parts = text.replace(" ", "").split(",")
    try:
        x, y = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y (two numbers); got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"expected two finite numbers X,Y; got {text!r}")
    return x, y


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number; got {text!r}")
    return v


def _positive(text: str) -> float:
    if text.strip().lower() in ("inf", "infinity"):
        return math.inf
    v = _finite(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number; got {text!r}")
    return v


def _latency(text: str) -> float | str:
    if text.strip().lower() == "measured":
        return "measured"
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected measured or a number of seconds >= 0; got {text!r}"
        ) from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(
            f"expected measured or a number of seconds >= 0; got {text!r}"
        )
    return v


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer; got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {text!r}")
    return v


class Progress:
    """Progress on stderr: a rewritten line on a terminal, a line every few seconds otherwise."""

    def __init__(self, label: str, enabled: bool = True, every: float = 2.0):
        self.label, self.enabled, self.every = label, enabled, every
        self.tty = sys.stderr.isatty()
        self._last = -math.inf
        self._open = False  # a terminal line without its newline yet

    def __call__(self, done: float, total: float, unit: str = "s") -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        final = done >= total - 1e-9
        if not final and now - self._last < (0.2 if self.tty else self.every):
            return
        self._last = now
        text = f"{self.label}: {done:.1f} / {total:.1f} {unit}"
        if self.tty:
            sys.stderr.write("\r" + text + ("\n" if final else ""))
            self._open = not final
        else:
            sys.stderr.write(text + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self._open:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self._open = False


# --- simulate ----------------------------------------------------------------------------------


def _add_simulate(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="one simulated run (default: the embedded sidewalk, danger-aware SM cost)",
        description="Simulate a robot crossing a sidewalk among replayed pedestrians (method §10). "
        "With no arguments: the embedded synthetic sidewalk, danger-aware SM cost.",
    )
    p.add_argument(
        "--scene",
        default="sidewalk",
        help=f"sidewalk (default, embedded) or a recorded one: {', '.join(scenes.SCENE_NAMES[1:])}",
    )
    p.add_argument("--data-dir", default=None, help=DATA_DIR_HELP)
    p.add_argument("--start", type=_point, default=None, metavar="X,Y", help="robot start (m)")
    p.add_argument(
        "--goal",
        type=_point,
        action="append",
        default=None,
        metavar="X,Y",
        help="robot goal (m); give it several times to visit the goals in order",
    )
    p.add_argument(
        "--patrol",
        action="store_true",
        help="after the last goal start again with the first, until the time limit",
    )
    p.add_argument(
        "--t0",
        type=_finite,
        default=None,
        metavar="SECONDS",
        help="start time in the sequence (s since its first annotated frame)",
    )
    p.add_argument(
        "--time-limit",
        type=_positive,
        default=None,
        metavar="SECONDS",
        help="length of the run (default: the scene's; at most what is left of the scene)",
    )
    p.add_argument(
        "--planner",
        default="rrtx",
        help="rrtx (default; with --cost and --model), rrtx-cv, social-force or orca",
    )
    p.add_argument("--cost", default="danger", help="danger (default) or length (rrtx)")
    p.add_argument(
        "--model",
        default="sm",
        help="sm (default), gmr, gmm, gmm-line (the paper's line integral), gmm-box or sm-timed "
        "(the timed danger, method §5b) (rrtx)",
    )
    p.add_argument(
        "--sampling",
        default="spacetime",
        help="how the danger of a space-time edge is sampled: spacetime (default: along its "
        "space-time length, method §5b) or spatial (the paper's: its spatial projection)",
    )
    p.add_argument(
        "--pedestrians",
        default="replay",
        help="replay (default: the recording) or reactive (social force, method §14)",
    )
    p.add_argument("--seed", type=_count, default=0, help="planner and scene seed")
    p.add_argument("--nodes", type=_count, default=None, help="RRTX nodes grown before the start")
    p.add_argument(
        "--sensor-radius",
        type=_positive,
        default=None,
        metavar="M",
        help="sensing radius (default 4 m; inf: every pedestrian in range)",
    )
    p.add_argument(
        "--latency",
        type=_latency,
        default=0.0,
        metavar="measured|SECONDS",
        help="0 (default): plans act at once; measured: the robot executes its previous plan "
        "until the measured planning time has passed in simulated time; or a fixed latency",
    )
    p.add_argument(
        "--discover-obstacles",
        action="store_true",
        help="static obstacles unknown until they come within the sensor radius",
    )
    p.add_argument(
        "--no-retime",
        dest="retime",
        action="store_false",
        help="follow each plan's own timing (rrtx): by default the plan's geometry runs at "
        "v_max where that costs no more and meets no more (timed) danger (docs/rrtx.md choice 19)",
    )
    p.add_argument("--out", default="out/simulate", help="output folder (default out/simulate)")
    p.add_argument("--rerun", default="off", help="off (default), save, spawn or serve")
    p.add_argument("--quiet", action="store_true", help="no progress, no metrics table")
    p.set_defaults(func=cmd_simulate)


def cmd_simulate(args) -> int:
    if args.rerun not in viewer.RERUN_MODES:
        raise CommandError(
            f"--rerun must be one of {', '.join(viewer.RERUN_MODES)}; got {args.rerun!r}"
        )
    if args.scene not in scenes.SCENE_NAMES:
        raise CommandError(
            f"--scene must be one of {', '.join(scenes.SCENE_NAMES)}; got {args.scene!r}"
        )
    if args.scene == "sidewalk" and args.data_dir is not None:
        raise CommandError("--data-dir is only for the recorded scenes, not --scene sidewalk")
    planner_name = planners.benchmark_name(args.planner, args.cost, args.model)
    if args.pedestrians not in PEDESTRIAN_MODES:
        raise CommandError(
            f"--pedestrians must be one of {', '.join(PEDESTRIAN_MODES)}; got {args.pedestrians!r}"
        )
    setup_jax_cache()
    scene = scenes.load_scene(args.scene, data_dir=args.data_dir, seed=args.seed)
    kw = {} if args.nodes is None else {"n_init": args.nodes}
    if args.sensor_radius is not None:
        kw["sensor_radius"] = args.sensor_radius
    config = simulation.RunConfig(
        start=args.start,
        goals=None if args.goal is None else tuple(args.goal),
        patrol=args.patrol,
        latency=args.latency,
        discover_obstacles=args.discover_obstacles,
        t0=args.t0,
        time_limit=args.time_limit,
        cost=args.cost,
        model=args.model,
        sampling=args.sampling,
        retime=args.retime,
        seed=args.seed,
        pedestrians=args.pedestrians,
        planner=args.planner,
        **kw,
    ).resolve(scene)
    out = Path(args.out)
    observer = None
    if args.rerun != "off":
        observer = viewer.RerunViewer(args.rerun, out / "recording.rrd")
    progress = Progress(f"simulate {scene.name} ({planner_name})", enabled=not args.quiet)
    tic = time.perf_counter()
    result = planners.simulate(
        scene, config, observer=observer, progress=lambda t, total: progress(t, total)
    )
    progress.close()
    result.write(out)
    wall = time.perf_counter() - tic
    if not args.quiet:
        print(format_metrics(result.metrics_json()))
        files = ["trajectory.csv", "metrics.json"] + (["recording.rrd"] * (args.rerun == "save"))
        print(
            f"{result.outcome} after {result.t[-1]:.1f} s simulated, {wall:.1f} s wall; "
            f"wrote {', '.join(str(out / f) for f in files)}"
        )
        if result.time_no_path > 0:
            print(f"no path to the goal for {result.time_no_path:.1f} s (the robot waited)")
    if args.rerun == "serve":
        # The server lives in this process: keep it up until the user is done watching.
        print("rerun: serving the recording; press Ctrl-C to stop", file=sys.stderr, flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return 0


def format_metrics(metrics: dict) -> str:
    """The metrics as an aligned two-column table."""
    width = max(len(k) for k in metrics)
    lines = []
    for k, v in metrics.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        elif isinstance(v, list) and v and all(isinstance(x, float | None) for x in v):
            v = "[" + ", ".join("-" if x is None else f"{x:.4g}" for x in v) + "]"
        lines.append(f"{k:<{width}}  {v}")
    return "\n".join(lines)


# --- experiment --------------------------------------------------------------------------------


def _add_experiment(sub) -> None:
    p = sub.add_parser(
        "experiment",
        help="many crossings, danger-aware (SM, GMR, GMM) vs length-only; tables and figures",
        description="Run the scenario set of planner.app.experiment on BIWI Hotel (resumable: "
        "finished runs in the results CSV are skipped), then write the summary and figures.",
    )
    p.add_argument("--data-dir", default=None, help=DATA_DIR_HELP)
    p.add_argument("--pairs", type=_count, default=experiment.N_PAIRS, help="start/goal pairs")
    p.add_argument("--seed", type=_count, default=0, help="seed of the scenario rule")
    p.add_argument(
        "--costs",
        default=",".join(experiment.COST_LABELS),
        help=f"comma-separated subset of {','.join(experiment.COST_CHOICES)}",
    )
    p.add_argument("--time-limit", type=_positive, default=experiment.TIME_LIMIT)
    p.add_argument("--nodes", type=_count, default=experiment.N_INIT)
    p.add_argument("--workers", type=_count, default=None, help="processes (default: all cores)")
    p.add_argument("--out", default="out/experiment", help="results folder")
    p.add_argument("--docs", default="docs", help="where the figures and the summary go")
    p.add_argument("--no-figures", action="store_true")
    p.set_defaults(func=cmd_experiment)


def cmd_experiment(args) -> int:
    costs = [c for c in args.costs.split(",") if c]
    bad = [c for c in costs if c not in experiment.COST_CHOICES]
    if bad or not costs:
        raise CommandError(
            f"--costs must be a subset of {','.join(experiment.COST_CHOICES)}; got {args.costs!r}"
        )
    if args.pairs < 1:
        raise CommandError(f"--pairs must be >= 1; got {args.pairs}")
    if args.workers == 0:
        raise CommandError("--workers must be >= 1")
    experiment.run_experiment(
        data_dir=args.data_dir,
        out_dir=Path(args.out),
        docs_dir=Path(args.docs),
        n_pairs=args.pairs,
        seed=args.seed,
        costs=costs,
        time_limit=args.time_limit,
        n_init=args.nodes,
        workers=args.workers,
        figures=not args.no_figures,
    )
    return 0


# --- benchmark ---------------------------------------------------------------------------------


def _names(text: str) -> list[str]:
    return [t for t in text.replace(" ", "").split(",") if t]


def _add_benchmark(sub) -> None:
    p = sub.add_parser(
        "benchmark",
        help="the social-navigation benchmark: scenes x pedestrian modes x planners, resumable",
        description="Run every combination of the scenes, pedestrian modes and planners over the "
        "same seeded start/goal pairs (planner.app.benchmark): one CSV row per finished run "
        "(resumable), a summary with 95 % intervals and paired tests against rrtx-sm, figures. "
        "Runs go over the cores (a local Dask cluster) or to --scheduler.",
    )
    p.add_argument(
        "--scenes",
        default=",".join(benchmark.SCENES),
        help=f"comma-separated, of {','.join(benchmark.SCENES)} (and sidewalk)",
    )
    p.add_argument(
        "--pedestrians",
        default=",".join(PEDESTRIAN_MODES),
        help=f"comma-separated, of {','.join(PEDESTRIAN_MODES)}",
    )
    p.add_argument(
        "--planners",
        default=",".join(PLANNER_NAMES),
        help=f"comma-separated, of {','.join(PLANNER_NAMES)}",
    )
    p.add_argument("--pairs", type=_count, default=benchmark.PAIRS, help="start/goal pairs a seed")
    p.add_argument("--seeds", type=_count, default=benchmark.SEEDS, help="seeds (0 .. S-1)")
    p.add_argument("--time-limit", type=_positive, default=benchmark.TIME_LIMIT)
    p.add_argument("--nodes", type=_count, default=benchmark.N_INIT, help="RRTX nodes grown first")
    p.add_argument("--data-dir", default=None, help="data folder (default: $HRDANGER_DATA)")
    p.add_argument("--out", default="out/benchmark", help="results folder")
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="a Dask scheduler (default: local)"
    )
    p.add_argument("--workers", type=_count, default=None, help="local processes (default: cores)")
    p.add_argument("--retry-errors", action="store_true", help="rerun the runs that failed")
    p.add_argument(
        "--latency",
        type=_latency,
        default=0.0,
        help="planning latency of every run: 0 (default), measured, or seconds (as hrnav "
        "simulate's); a results file holds one setting",
    )
    p.add_argument(
        "--sampling",
        default="spacetime",
        help="danger sampling of every run: spacetime (default) or spatial (the paper's), as "
        "hrnav simulate's; a results file holds one setting",
    )
    p.add_argument(
        "--no-retime",
        dest="retime",
        action="store_false",
        help="the RRTX planners follow each plan's own timing (as hrnav simulate --no-retime); "
        "a results file holds one setting",
    )
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument(
        "--pedestrian-ade",
        default=None,
        metavar="FILE",
        help="only measure the reactive people without a robot against their recordings, per "
        "scene, into FILE (Markdown) and its figures beside it (FILE with .json); no runs",
    )
    p.add_argument(
        "--ade-window", type=_positive, default=None, metavar="SECONDS", help=argparse.SUPPRESS
    )
    p.set_defaults(func=cmd_benchmark)


def cmd_benchmark(args) -> int:
    if args.pairs < 1:
        raise CommandError(f"--pairs must be >= 1; got {args.pairs}")
    if args.seeds < 1:
        raise CommandError(f"--seeds must be >= 1; got {args.seeds}")
    if args.workers == 0:
        raise CommandError("--workers must be >= 1; got 0")
    setup_jax_cache()
    if args.pedestrian_ade:
        names = benchmark.check_names(
            "scenes", _names(args.scenes), benchmark.SCENES + ("sidewalk",)
        )
        doc = benchmark.ade_figures(names, args.data_dir, args.ade_window)
        text = benchmark.ade_markdown(doc)
        out = Path(args.pedestrian_ade)
        out.parent.mkdir(parents=True, exist_ok=True)
        # the figures beside the table, which hrnav results renders from them
        out.with_suffix(".json").write_text(json.dumps(doc, indent=1) + "\n")
        out.write_text(text)
        print(text, end="")
        return 0
    benchmark.run_benchmark(
        _names(args.scenes),
        _names(args.pedestrians),
        _names(args.planners),
        Path(args.out),
        all_planners=PLANNER_NAMES,
        n_pairs=args.pairs,
        n_seeds=args.seeds,
        time_limit=args.time_limit,
        nodes=args.nodes,
        data_dir=args.data_dir,
        scheduler=args.scheduler,
        workers=args.workers,
        retry_errors=args.retry_errors,
        latency=args.latency,
        sampling=args.sampling,
        retime=args.retime,
        figures=not args.no_figures,
        log=(lambda *_: None) if args.quiet else benchmark.main_log,
    )
    return 0


# --- fit, evaluate, bench ----------------------------------------------------------------------


def _delegate(command: str, argv: Sequence[str]) -> int:
    argv = list(argv)
    benchmark_option = any(a == "--benchmark" or a.startswith("--benchmark=") for a in argv)
    if command in DATA_COMMANDS and benchmark_option:
        # the leave-one-out benchmark's fit / evaluate (they check the benchmark's name)
        main = benchmark_command.fit_main if command == "fit" else benchmark_command.evaluate_main
        return int(main(argv) or 0)
    rc = DELEGATED[command].main(argv)
    return int(rc or 0)


def cmd_bench(args) -> int:
    if args.runs is not None and args.runs < 1:
        raise CommandError(f"--runs must be >= 1, got {args.runs}")
    if args.host_check:
        # only the host's speed readings against the Hotel replay tick, one process a row
        runs = 12 if args.runs is None else args.runs
        rows = bench_runs.host_check(args.host_check, runs=runs, quick=args.quick)
        print(bench_runs.host_check_markdown(rows), end="")
        return 0
    args.runs = 1 if args.runs is None else args.runs
    if args.scaling:
        # only the plaza tick against people in view and graph size, one JSON line per row
        rows = planner_bench.tick_scaling(path=args.scaling)
        print(planner_bench.scaling_markdown(rows), end="")
        return 0
    command = "hrnav bench" + (f" --runs {args.runs}" if args.runs > 1 else "")
    command += " --quick" if args.quick else ""
    command += f" --soak {args.soak:g}" if args.soak is not None else ""
    command += f" --json {args.json}" if args.json else ""
    if args.resume and not args.json:
        raise CommandError("--resume needs --json FILE, got none")
    if args.soak is not None and args.soak < 0:
        raise CommandError(f"--soak must be >= 0, got {args.soak:g}")
    try:
        doc = bench_runs.run(
            args.runs,
            quick=args.quick,
            json_path=args.json,
            command=command,
            resume=args.resume,
            soak=args.soak,
            soak_plot=args.soak_plot,
            soak_json=args.soak_json,
        )
    except bench_runs.ResumeError as e:
        raise CommandError(str(e)) from None
    print(json.dumps(bench_runs.scalar_figures(doc), indent=2, default=float))
    rows = [r for r in results.BENCH_TABLE if r.key in doc["figures"]]
    print(results.bench_table(doc, rows))
    if args.json:
        print(
            f"bench: wrote {args.json} (render the README's table: hrnav results)", file=sys.stderr
        )
    return 0


def cmd_results(args) -> int:
    argv = (["--check"] if args.check else []) + (["--root", args.root] if args.root else [])
    return results.main(argv)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hrnav",
        description="Danger-aware robot navigation among people: simulation, experiments, "
        "model fitting and evaluation, benchmarks.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    _add_simulate(sub)
    _add_experiment(sub)
    _add_benchmark(sub)
    for name, text in (
        (
            "fit",
            "fit the GMM/GMR and calibrate the SM (writes data/models/; with --benchmark eth-ucy "
            "the leave-one-out fits, data/models/eth-ucy/)",
        ),
        (
            "evaluate",
            "evaluate the motion models on held-out tracks (with --benchmark eth-ucy: on the "
            "ETH/UCY leave-one-out benchmark)",
        ),
        (
            "patrols",
            "600 s Hotel patrols with each RRTX navigator: goals and contacts per minute "
            "(resumable JSON lines)",
        ),
        ("figures", "Fig. 2b and Fig. 3 from a benchmark folder's runs (--benchmark DIR)"),
    ):
        p = sub.add_parser(name, help=text, add_help=False, description=text)
        p.add_argument(
            "args", nargs=argparse.REMAINDER, help=f"options of {DELEGATED[name].__name__}"
        )
        p.set_defaults(func=lambda a, c=name: _delegate(c, a.args))
    p = sub.add_parser(
        "bench",
        help="the benchmarks of method §13",
        description="Run every benchmark of method §13 (the engine's, the planner's, the Hotel "
        "replay's when the BIWI data is found) and print the figures; with --runs N, N times, "
        "each in a fresh process, with the median and range of every figure.",
    )
    p.add_argument(
        "--json",
        default=None,
        metavar="FILE",
        help="write the figures here (rewritten after every run)",
    )
    p.add_argument(
        "--runs",
        type=int,
        default=None,
        help="repeat the whole benchmark this many times (default 1; with --host-check, the "
        "processes, default 12)",
    )
    p.add_argument(
        "--quick", action="store_true", help="tiny sizes: every figure exists, none means anything"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the runs FILE holds (measured at this commit, same sizes) up to --runs",
    )
    p.add_argument(
        "--soak",
        type=_finite,
        default=None,
        metavar="SECONDS",
        help="simulated seconds of the Hotel patrol soak run (default 600, with --quick 0; 0 "
        "skips it)",
    )
    p.add_argument("--soak-plot", default=None, metavar="FILE", help="draw the soak curve here")
    p.add_argument(
        "--scaling",
        default=None,
        metavar="FILE",
        help="only the plaza tick against people in view (5-60) and graph size (1,000-30,000 "
        "nodes): one JSON line per row to FILE (resumed when it exists; docs/results/"
        "scaling.jsonl renders docs/rrtx.md's table), the table to stdout",
    )
    p.add_argument(
        "--host-check",
        default=None,
        metavar="FILE",
        help="only the host's speed readings against the Hotel replay tick: --runs fresh "
        "processes (default 12), each reading the host's speed, timing the replay's "
        "ticks and reading it again; one JSON line each to FILE (resumed when it exists), the "
        "table and correlations to stdout",
    )
    p.add_argument(
        "--soak-json",
        default=None,
        metavar="FILE",
        help="write the soak's metrics, checks and note here (docs/results/soak.json renders "
        "docs/results/soak.md)",
    )
    p.set_defaults(func=cmd_bench)
    p = sub.add_parser(
        "results",
        help="re-render the generated tables and figures of the README and docs/results",
        description=results.__doc__.split("\n")[0]
        + " Re-renders every results file from its data file; nothing is re-measured.",
    )
    p.add_argument("--check", action="store_true", help="list the files that differ, write none")
    p.add_argument("--root", default=None, help="repository root (default: this checkout)")
    p.set_defaults(func=cmd_results)
    return parser


_NEGATIVE = re.compile(r"^-\d|^-\.\d")


def _join_negative_values(argv: list[str]) -> list[str]:
    """``--start -0.9,-5.1`` as ``--start=-0.9,-5.1``: argparse would take the value for an
    option, and negative coordinates are common on the BIWI maps."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok.startswith("--") and "=" not in tok and i + 1 < len(argv):
            if _NEGATIVE.match(argv[i + 1]):
                out.append(f"{tok}={argv[i + 1]}")
                i += 2
                continue
        out.append(tok)
        i += 1
    return out


def option_wording(message: str, command: str) -> str:
    """``message`` with its leading parameter name replaced by the option of ``command`` that
    sets it (``time_limit must be ...`` -> ``--time-limit must be ...``), else unchanged."""
    name, sep, rest = message.partition(" ")
    return OPTIONS.get(command, {}).get(name, name) + sep + rest


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hrnav`` console script; returns the exit status."""
    # before any computation: XLA reads its flags once, when its backend starts
    use_wide_vectors()
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        argv = ["simulate"]  # the quick start: `hrnav` alone runs the embedded default
    if argv[0] in DELEGATED:
        # Those parse their own options (argparse's REMAINDER drops a leading option such as
        # --help or --data-dir, so they are handed over before parsing).
        try:
            return _delegate(argv[0], argv[1:])
        except (CommandError, ValueError, FileNotFoundError) as e:
            message = str(e).splitlines()[0] if str(e) else type(e).__name__
            print(f"hrnav {argv[0]}: error: {message}", file=sys.stderr)
            return 2
    argv = _join_negative_values(argv)
    args = parser.parse_args(argv)
    prog = f"hrnav {args.command}"
    try:
        return args.func(args)
    except ModuleNotFoundError as e:
        extra = OPTIONAL_EXTRAS.get((e.name or "").split(".")[0])
        if extra is None:
            raise
        print(
            f"{prog}: error: this needs {e.name}, an optional dependency: "
            f"pip install 'hrdanger[{extra}]'",
            file=sys.stderr,
        )
        return 2
    except (CommandError, ValueError, FileNotFoundError) as e:
        message = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"{prog}: error: {option_wording(message, args.command)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
