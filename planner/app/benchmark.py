"""``hrnav benchmark``: the social-navigation benchmark over scenes, pedestrian modes and planners.

Every combination of ``--scenes`` x ``--pedestrians`` x ``--planners`` runs over the same seeded
start/goal pairs of each scene (:mod:`planner.sim.scenarios`: ``--pairs`` pairs for each of
``--seeds`` seeds), so every comparison is paired. One run is one CSV row of ``DIR/results.csv``
(:data:`CSV_COLUMNS`), written and flushed by the client as soon as the run finishes:

- **Resumable by construction**: a rerun reads the finished rows, truncates a last line cut off
  by a kill, and runs only the missing combinations; a run that failed is an ``error`` row (its
  message in ``error``), never a crash, and is not rerun unless ``--retry-errors``.
- **Where runs go**: Dask distributed. By default a ``LocalCluster`` of one single-threaded worker
  process per core; ``--scheduler ADDRESS`` sends them to a running cluster instead, unchanged
  otherwise (the workers need the project installed and the data folder at the same path).
  Every worker uses the command line's persistent XLA compilation cache (``HRNAV_JAX_CACHE``),
  so only the first run on a machine compiles; each row has ``compile_s`` (the wall time during
  which the run was tracing, lowering or compiling, the union of those ``jax.monitoring``
  intervals, several threads compiling at once counted once), ``compiles`` (XLA compilations
  the persistent cache did not answer: every one when the cache is off), ``run_s`` (the rest of
  the run) and ``wall_s``.
- **Order**: scenario by scenario (an interrupted benchmark has whole scenarios), the slow GMM
  planner after the others.
- ``summary.md`` is rendered from ``results.csv`` alone (:func:`summarize`), so it regenerates
  exactly; ``figures/`` has per scene a metric-by-planner chart with 95 % intervals and one
  trajectory overlay (pair 0 of the first seed; its runs' trajectories are kept in
  ``trajectories/``).
"""

from __future__ import annotations

import collections
import csv
import dataclasses
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import jax
import numpy as np

from planner.app import benchmark_figures
from planner.app.experiment import fmt_ci, mean_ci, metric_value, p_text, paired
from planner.app.jax_cache import setup_jax_cache
from planner.sim import planners as planners_mod
from planner.sim import scenarios as scen
from planner.sim import scenes, simulation
from planner.sim.pedestrians import PEDESTRIAN_MODES, reactive_ade

__all__ = [
    "SCENES",
    "CSV_COLUMNS",
    "Job",
    "plan_jobs",
    "run_job",
    "run_benchmark",
    "read_results",
    "summarize",
    "write_summary",
    "REFERENCE",
    "ade_figures",
    "ade_markdown",
    "ade_table",
]

#: The benchmark's scenes (``sidewalk``, the embedded one, is accepted too: no dataset needed).
SCENES = ("biwi-hotel", "biwi-eth", "ucy-zara01", "ucy-zara02", "ucy-students03")
#: The planner the paired tests compare with: the danger-aware RRTX (SM).
REFERENCE = "rrtx-sm"
#: Planners run after all the others (the GMM danger engine is by far the slowest).
SLOW = ("rrtx-gmm", "rrtx-gmm-line")
PAIRS = 20
SEEDS = 1
TIME_LIMIT = 20.0
N_INIT = 500

#: The metric columns, in the order of the summary.
METRICS = (
    "success",
    "collisions_robot_on_person",
    "collisions_person_on_robot",
    "timeout",
    "time_to_goal",
    "path_length_ratio",
    "path_irregularity",
    "min_distance",
    "intimate_intrusions",
    "personal_intrusions",
    "social_intrusions",
    "danger_frequency",
    "jerk",
    "time_not_moving",
    "side_switches",
    "tick_ms_median",
    "tick_ms_p95",
)
KEY = ("scene", "pedestrians", "planner", "pair", "seed")
CSV_COLUMNS = (
    KEY
    + METRICS
    + (
        "collisions",
        "outcome",
        "start_x",
        "start_y",
        "goal_x",
        "goal_y",
        "t0",
        "time_limit",
        "nodes",
        "latency",
        "sampling",
        "retime",
        "latency_ticks_mean",
        "ticks_late",
        "trajectory_sha",
        "wall_s",
        "compile_s",
        "compiles",
        "run_s",
        "error",
    )
)
TEXT = {
    "scene",
    "pedestrians",
    "planner",
    "outcome",
    "error",
    "latency",
    "sampling",
    "trajectory_sha",
}
#: The settings every row of one results file shares (a resume with others is refused).
SETTINGS = ("time_limit", "nodes", "latency", "sampling", "retime")
#: The sampling of a row written before the column existed: the paper's (the only one then).
LEGACY_SAMPLING = "spatial"
#: The retiming of a row written before the column existed: none (the plans' own timing).
LEGACY_RETIME = False


@dataclasses.dataclass(frozen=True)
class Job:
    """One run: a scenario of a scene, a pedestrian mode and a planner."""

    scenario: scen.Scenario
    pedestrians: str
    planner: str
    time_limit: float
    nodes: int
    data_dir: str | None
    keep_trajectory: bool = False
    latency: float | str = 0.0
    #: how the untimed danger models sample a space-time edge (``RunConfig.sampling``)
    sampling: str = "spacetime"
    #: the RRTX navigators' retimed execution (``RunConfig.retime``; the baselines ignore it)
    retime: bool = True

    @property
    def key(self) -> tuple:
        s = self.scenario
        return (s.scene, self.pedestrians, self.planner, s.pair, s.seed)


# --- the workers ------------------------------------------------------------------------------

_SCENE_CACHE: dict = {}
#: XLA backend compilations asked for, and those the persistent cache answered
_COMPILE = {"backend": 0, "hits": 0}
_INTERVALS: list[tuple[float, float]] = []
_LISTENING = False
#: What each worker process runs with: one XLA thread (the workers are the parallelism).
WORKER_ENV = {
    "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
_BACKEND_COMPILE = "/jax/core/compile/backend_compile_duration"
_COMPILE_EVENTS = (
    "/jax/core/compile/jaxpr_trace_duration",
    "/jax/core/compile/jaxpr_to_mlir_module_duration",
    _BACKEND_COMPILE,
)


def _on_duration(name: str, seconds: float, **_) -> None:
    # the event ends now; compilations on several threads overlap, so the wall time spent
    # compiling is the length of the union of the intervals (kept in _compile_wall)
    if name == _BACKEND_COMPILE:
        _COMPILE["backend"] += 1
    if name in _COMPILE_EVENTS:
        end = time.perf_counter()
        _INTERVALS.append((end - seconds, end))


def _compile_wall(since: float) -> float:
    """Seconds of wall time after ``since`` during which something was compiling."""
    spans = sorted((max(a, since), b) for a, b in _INTERVALS if b > since)
    total, cur_a, cur_b = 0.0, None, None
    for a, b in spans:
        if cur_b is None or a > cur_b:
            if cur_b is not None:
                total += cur_b - cur_a
            cur_a, cur_b = a, b
        else:
            cur_b = max(cur_b, b)
    if cur_b is not None:
        total += cur_b - cur_a
    return total


def _on_event(name: str, **_) -> None:
    # a cache hit still passes through the backend-compile interval (it wraps the cache read)
    if name == "/jax/compilation_cache/cache_hits":
        _COMPILE["hits"] += 1


def _compiled() -> int:
    """XLA compilations so far that the persistent cache did not answer."""
    return _COMPILE["backend"] - _COMPILE["hits"]


def worker_setup() -> None:
    """Once per worker process: the persistent compilation cache and the compile counters.
    (XLA reads its flags when its backend starts, at the first computation of the process, so
    the single-thread flags set here hold on a worker started without them.)"""
    global _LISTENING
    if _LISTENING:
        return
    for k, v in WORKER_ENV.items():
        if k == "XLA_FLAGS":
            if "intra_op_parallelism_threads" not in os.environ.get(k, ""):
                os.environ[k] = (os.environ.get(k, "") + " " + v).strip()
        else:
            os.environ.setdefault(k, v)
    setup_jax_cache()
    jax.monitoring.register_event_duration_secs_listener(_on_duration)
    jax.monitoring.register_event_listener(_on_event)
    _LISTENING = True


def load_scene(name: str, data_dir: str | None):
    """A scene by name, cached per process (a worker loads each scene once)."""
    key = (name, data_dir)
    if key not in _SCENE_CACHE:
        _SCENE_CACHE[key] = scenes.load_scene(name, data_dir=data_dir)
    return _SCENE_CACHE[key]


def _base_row(job: Job) -> dict:
    s = job.scenario
    return {
        "scene": s.scene,
        "pedestrians": job.pedestrians,
        "planner": job.planner,
        "pair": s.pair,
        "seed": s.seed,
        "start_x": s.start[0],
        "start_y": s.start[1],
        "goal_x": s.goal[0],
        "goal_y": s.goal[1],
        "t0": s.t0,
        "time_limit": job.time_limit,
        "nodes": job.nodes,
        "latency": str(job.latency),
        "sampling": job.sampling,
        "retime": job.retime,
        "error": "",
    }


def simulate_job(job: Job, scene):
    """The run of ``job`` on ``scene``: :func:`planner.sim.planners.simulate` with the job's
    scenario, planner and pedestrians (a ``RunResult``)."""
    s = job.scenario
    cfg = simulation.RunConfig(
        start=s.start,
        goal=s.goal,
        t0=s.t0,
        time_limit=job.time_limit,
        seed=s.planner_seed,
        n_init=job.nodes,
        pedestrians=job.pedestrians,
        planner=job.planner,
        latency=job.latency,
        sampling=job.sampling,
        retime=job.retime,
    )
    return planners_mod.simulate(scene, cfg)


def trajectory_sha(t: np.ndarray, xy: np.ndarray) -> str:
    """A fingerprint of a driven trajectory: the first 16 hex digits of the SHA-256 of its
    tick times and positions rounded to 1 mm. Two runs with the same fingerprint drove the same
    path at the same times (the summary counts them: such a comparison says nothing about the
    planners' differences)."""
    import hashlib

    a = np.round(np.column_stack([np.asarray(t, float), np.asarray(xy, float)]) * 1000.0)
    return hashlib.sha256(np.ascontiguousarray(a.astype(np.int64)).tobytes()).hexdigest()[:16]


def run_job(job: Job, simulate: Callable | None = None) -> dict:
    """One run on a worker: its CSV row, an ``error`` row instead of an exception."""
    worker_setup()
    row = _base_row(job)
    m0 = _compiled()
    _INTERVALS.clear()
    tic = time.perf_counter()
    try:
        scene = load_scene(job.scenario.scene, job.data_dir)
        result = (simulate or simulate_job)(job, scene)
        m = result.metrics
        row.update({k: m.get(k) for k in METRICS if k in m})
        row.update(
            success=bool(m["success"]),
            timeout=result.outcome == "time_limit",
            collisions=m.get("collisions"),
            outcome=result.outcome,
            latency_ticks_mean=m.get("latency_ticks_mean"),
            ticks_late=m.get("ticks_late"),
            trajectory_sha=trajectory_sha(result.t, result.xy),
        )
        if job.keep_trajectory:
            row["_trajectory"] = np.stack([result.t, result.xy[:, 0], result.xy[:, 1]], axis=1)
    except Exception as e:  # a failed run is a row: the benchmark goes on
        row.update(outcome="error", error=f"{type(e).__name__}: {e}".splitlines()[0][:300])
    wall = time.perf_counter() - tic
    compile_s = min(_compile_wall(tic), wall)
    row.update(
        wall_s=round(wall, 4),
        compile_s=round(compile_s, 4),
        compiles=_compiled() - m0,
        run_s=round(max(wall - compile_s, 0.0), 4),
    )
    return row


# --- the plan ---------------------------------------------------------------------------------


def check_names(kind: str, names: Sequence[str], allowed: Sequence[str]) -> list[str]:
    """``names`` if every one is in ``allowed`` (and there is one), else a ``ValueError``
    naming ``kind`` and the bad value."""
    names = list(names)
    if not names:
        raise ValueError(f"{kind} must name at least one of {', '.join(allowed)}; got none")
    for n in names:
        if n not in allowed:
            raise ValueError(f"{kind} must be among {', '.join(allowed)}; got {n!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"{kind} names one twice; got {','.join(names)}")
    return names


def plan_jobs(
    scene_objs: dict,
    pedestrians: Sequence[str],
    planners: Sequence[str],
    n_pairs: int,
    seeds: Sequence[int],
    time_limit: float,
    nodes: int,
    data_dir: str | None,
    latency: float | str = 0.0,
    sampling: str = "spacetime",
    retime: bool = True,
) -> list[Job]:
    """Every combination, in the benchmark's order (module docstring)."""
    per_scene = {
        name: scen.draw_scenarios(scene, n_pairs, seeds=seeds, time_limit=time_limit)
        for name, scene in scene_objs.items()
    }
    first_seed = seeds[0] if len(seeds) else None
    jobs = []
    for slow in (False, True):
        for seed in seeds:
            for i in range(n_pairs):
                for name in scene_objs:
                    sc = next(s for s in per_scene[name] if s.pair == i and s.seed == seed)
                    for mode in pedestrians:
                        for planner in planners:
                            if (planner in SLOW) != slow:
                                continue
                            keep = i == 0 and seed == first_seed
                            jobs.append(
                                Job(
                                    sc,
                                    mode,
                                    planner,
                                    time_limit,
                                    nodes,
                                    data_dir,
                                    keep,
                                    latency,
                                    sampling,
                                    retime,
                                )
                            )
    return jobs


# --- the results file -------------------------------------------------------------------------


def _parse(k: str, v: str | None):
    if v is None or v == "":
        return None
    if k in TEXT:
        return v
    if v in ("True", "False"):
        return v == "True"
    try:
        return float(v)
    except ValueError:
        return v


def repair_tail(path: Path) -> int:
    """Truncates ``path`` after its last complete line (a kill can cut the last row short);
    returns the bytes dropped."""
    if not path.exists():
        return 0
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return 0
    keep = data.rfind(b"\n") + 1
    with open(path, "r+b") as f:
        f.truncate(keep)
    return len(data) - keep


def read_results(path: Path) -> list[dict]:
    """The rows of a ``results.csv`` (values parsed: numbers, booleans, text, None)."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is not None and tuple(reader.fieldnames) != CSV_COLUMNS:
            raise ValueError(
                f"out {str(path)!r} has other columns than this benchmark writes; use another --out"
            )
        return [{k: _parse(k, v) for k, v in raw.items()} for raw in reader]


def check_settings(
    rows,
    time_limit: float,
    nodes: int,
    latency,
    path,
    sampling: str = "spacetime",
    retime: bool = True,
) -> None:
    """A ``ValueError`` naming the file and the setting when a row of ``rows`` was run with
    another time limit, graph size, latency, danger sampling or retiming than this benchmark
    asks for: a resumed file holds runs of one size only (a row without a sampling was the
    paper's, one without a retiming followed its plans' own timing)."""
    option = {
        "time_limit": "--time-limit",
        "nodes": "--nodes",
        "latency": "--latency",
        "sampling": "--sampling",
        "retime": "retiming",  # on by default, off with --no-retime
    }
    show = {
        "time_limit": lambda v: f"{float(v):g}",
        "nodes": lambda v: f"{int(v)}",
        "latency": str,
        "sampling": str,
        "retime": lambda v: "on" if v in (True, "True") else "off",
    }
    want = {
        "time_limit": time_limit,
        "nodes": nodes,
        "latency": latency,
        "sampling": sampling,
        "retime": retime,
    }
    for r in rows:
        for k in SETTINGS:
            have = r.get(k)
            if k == "sampling" and not have:
                have = LEGACY_SAMPLING
            if k == "retime" and have in (None, ""):
                have = LEGACY_RETIME
            if have is None or show[k](have) != show[k](want[k]):
                raise ValueError(
                    f"out {str(path)!r} holds runs with {option[k]} "
                    f"{'(none)' if have is None else show[k](have)}, this benchmark asks "
                    f"{show[k](want[k])}; use another --out or the same option"
                )


def row_key(row: dict) -> tuple:
    return (row["scene"], row["pedestrians"], row["planner"], int(row["pair"]), int(row["seed"]))


def _format(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    if isinstance(v, float | np.floating):
        return "" if not math.isfinite(v) else repr(float(v))
    return str(v)


def _write_trajectory(out_dir: Path, row: dict, traj: np.ndarray) -> None:
    d = out_dir / "trajectories" / row["scene"]
    d.mkdir(parents=True, exist_ok=True)
    name = f"{row['pedestrians']}__{row['planner']}__p{row['pair']}s{row['seed']}.csv"
    tmp = d / (name + ".tmp")
    np.savetxt(tmp, traj, delimiter=",", header="t,x,y", comments="", fmt="%.4f")
    os.replace(tmp, d / name)


# --- running it ---------------------------------------------------------------------------------


class _Local:
    """A ``LocalCluster`` of single-threaded worker processes and its client."""

    def __init__(self, workers: int):
        from distributed import Client, LocalCluster

        self.cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env=dict(WORKER_ENV),
        )
        self.client = Client(self.cluster)

    def close(self) -> None:
        self.client.close()
        self.cluster.close()


def connect(scheduler: str | None, workers: int | None, timeout: float = 10.0):
    """A Dask client: to ``scheduler`` when given (``ValueError`` naming it when it does not
    answer within ``timeout``), else to a new local cluster of ``workers`` processes."""
    from distributed import Client

    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{timeout}s")
        except (OSError, TimeoutError, ValueError) as e:
            reason = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise ValueError(f"scheduler {scheduler!r} does not answer: {reason}") from None
        return client, client.close
    local = _Local(workers or os.cpu_count() or 1)
    return local.client, local.close


def run_benchmark(
    scenes_: Sequence[str],
    pedestrians: Sequence[str],
    planners: Sequence[str],
    out_dir: Path,
    *,
    all_planners: Sequence[str],
    n_pairs: int = PAIRS,
    n_seeds: int = SEEDS,
    time_limit: float = TIME_LIMIT,
    nodes: int = N_INIT,
    data_dir: str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    retry_errors: bool = False,
    latency: float | str = 0.0,
    sampling: str = "spacetime",
    retime: bool = True,
    figures: bool = True,
    runner: Callable[[Job], dict] = run_job,
    log=print,
) -> list[dict]:
    """Runs (or resumes) the benchmark into ``out_dir``; returns the rows of ``results.csv``.

    Everything that can be wrong with the input is checked before anything is written: the
    names (``ValueError`` naming the option), every scene's files, the scenarios, the
    scheduler, and that a results file to resume holds runs of the same :data:`SETTINGS`.
    ``runner`` runs one :class:`Job` on a worker (:func:`run_job`). ``latency``: the planning
    latency of every run (``0``, ``"measured"`` or seconds; ``RunConfig.latency``);
    ``sampling``: the danger sampling of every run (``RunConfig.sampling``); ``retime``: the
    RRTX navigators' retimed execution (``RunConfig.retime``).
    """
    scenes_ = check_names("scenes", scenes_, SCENES + ("sidewalk",))
    pedestrians = check_names("pedestrians", pedestrians, PEDESTRIAN_MODES)
    planners = check_names("planners", planners, all_planners)
    if sampling not in simulation.SAMPLINGS:
        raise ValueError(
            f"sampling must be one of {', '.join(simulation.SAMPLINGS)}; got {sampling!r}"
        )
    if n_pairs < 1:
        raise ValueError(f"n_pairs must be >= 1; got {n_pairs}")
    if n_seeds < 1:
        raise ValueError(f"n_seeds must be >= 1; got {n_seeds}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1; got {workers}")
    scene_objs = {name: load_scene(name, data_dir) for name in scenes_}  # fails on missing files
    jobs = plan_jobs(
        scene_objs,
        pedestrians,
        planners,
        n_pairs,
        range(n_seeds),
        time_limit,
        nodes,
        data_dir,
        latency,
        sampling,
        retime,
    )
    out_dir = Path(out_dir)
    csv_path = out_dir / "results.csv"
    # a foreign results file, or one of other settings, is refused before anything is written
    rows = read_results(csv_path)
    if rows and not csv_path.read_bytes().endswith(b"\n"):
        rows = rows[:-1]  # a last line cut off by a kill, dropped below
    check_settings(rows, time_limit, nodes, latency, csv_path, sampling, retime)
    client, close = connect(scheduler, workers)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        dropped = repair_tail(csv_path)
        if dropped:
            log(f"benchmark: dropped a cut-off last line of {csv_path} ({dropped} bytes)")
        rows = read_results(csv_path)
        if retry_errors and any(r["outcome"] == "error" for r in rows):
            rows = [r for r in rows if r["outcome"] != "error"]
            _rewrite(csv_path, rows)
        done = {row_key(r) for r in rows if r.get("outcome")}
        todo = [j for j in jobs if j.key not in done]
        total = len(jobs)
        n_workers = len(client.scheduler_info().get("workers", {})) or "?"
        log(
            f"benchmark: {total} runs ({total - len(todo)} already in {csv_path}), "
            f"{len(todo)} to go on {n_workers} workers"
        )
        _execute(client, todo, csv_path, out_dir, total - len(todo), total, runner, log)
    finally:
        close()
    rows = read_results(csv_path)
    write_summary(out_dir)
    if figures:
        benchmark_figures.write_figures(rows, scene_objs, out_dir)
    log(f"benchmark: wrote {csv_path} and {out_dir / 'summary.md'}")
    return rows


def _rewrite(path: Path, rows: list[dict]) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _format(r.get(k)) for k in CSV_COLUMNS})
    os.replace(tmp, path)


def _execute(client, jobs, csv_path: Path, out_dir: Path, n_done, total, runner, log) -> None:
    from distributed import as_completed

    new_file = not csv_path.exists() or csv_path.stat().st_size == 0
    with open(csv_path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        if new_file:
            writer.writeheader()
            f.flush()
        if not jobs:
            return
        futures = {client.submit(runner, j, pure=False): j for j in jobs}
        tic = time.perf_counter()
        for k, fut in enumerate(as_completed(futures), start=1):
            job = futures[fut]
            try:
                row = fut.result()
            except Exception as e:  # the worker died, or the runner itself failed
                row = _base_row(job)
                row.update(outcome="error", error=f"{type(e).__name__}: {e}".splitlines()[0])
            traj = row.pop("_trajectory", None)
            if traj is not None:
                _write_trajectory(out_dir, row, np.asarray(traj))
            writer.writerow({c: _format(row.get(c)) for c in CSV_COLUMNS})
            f.flush()
            os.fsync(f.fileno())
            rate = (time.perf_counter() - tic) / k
            log(
                f"benchmark: {n_done + k}/{total} {row['scene']} {row['pedestrians']} "
                f"{row['planner']} pair {row['pair']} seed {row['seed']}: {row['outcome']} "
                f"({row.get('wall_s', 0) or 0:.1f} s), ETA {rate * (len(jobs) - k) / 60:.1f} min"
            )


# --- the summary --------------------------------------------------------------------------------


def _ordered(values, order) -> list:
    present = set(values)
    return [v for v in order if v in present] + sorted(present - set(order))


def summarize(rows: list[dict]) -> str:
    """The Markdown summary of ``rows`` (as :func:`read_results` gives them): per scene and
    pedestrian mode, each metric's mean ± 95 % t interval per planner, then the paired
    differences against :data:`REFERENCE` with their interval and the paired t-test and
    Wilcoxon signed-rank p-values; the cost of a run per planner; the errors."""
    ok = [r for r in rows if r.get("outcome") not in (None, "error")]
    errors = [r for r in rows if r.get("outcome") == "error"]
    scene_list = _ordered({r["scene"] for r in rows}, SCENES + ("sidewalk",))
    planners = _ordered({r["planner"] for r in rows}, planners_mod.PLANNER_NAMES)
    planners = [REFERENCE] * (REFERENCE in planners) + [p for p in planners if p != REFERENCE]
    modes = _ordered({r["pedestrians"] for r in rows}, PEDESTRIAN_MODES)
    units = sorted({(int(r["pair"]), int(r["seed"])) for r in rows})
    lines = [
        "# Social-navigation benchmark",
        "",
        f"{len(rows)} runs ({len(errors)} errors): {len(scene_list)} scenes x {len(modes)} "
        f"pedestrian modes x {len(planners)} planners over {len(units)} start/goal pairs "
        "(pair, seed) a scene. Means ± 95 % Student-t half-width over the finished runs where "
        "the metric is defined (n in brackets where fewer); `success` and `timeout` are shares "
        "of runs, collisions counts per run, intrusions and danger_frequency shares of the "
        "run's time (definitions: docs/simulation.md).",
        "",
    ]
    index = {
        (r["scene"], r["pedestrians"], r["planner"], int(r["pair"]), int(r["seed"])): r for r in ok
    }
    for scene in scene_list:
        for mode in modes:
            cell_units = sorted(
                {
                    (int(r["pair"]), int(r["seed"]))
                    for r in rows
                    if r["scene"] == scene and r["pedestrians"] == mode
                }
            )
            if not cell_units:
                continue
            here = [p for p in planners if any((scene, mode, p, *u) in index for u in cell_units)]
            if not here:
                continue
            table = {
                p: {
                    m: np.array(
                        [
                            metric_value(index[(scene, mode, p, *u)], m)
                            if (scene, mode, p, *u) in index
                            else math.nan
                            for u in cell_units
                        ]
                    )
                    for m in METRICS
                }
                for p in here
            }
            lines += [
                f"## {scene}, {mode} pedestrians",
                "",
                "| metric | " + " | ".join(here) + " |",
                "| --- | " + " | ".join("---" for _ in here) + " |",
            ]
            for m in METRICS:
                cells = []
                for p in here:
                    mean, half, n = mean_ci(table[p][m])
                    cell = fmt_ci(mean, half)
                    if 0 < n < len(cell_units):
                        cell += f" [{n}]"
                    cells.append(cell)
                lines.append(f"| {m} | " + " | ".join(cells) + " |")
            others = [p for p in here if p != REFERENCE]
            if REFERENCE in here and others:
                lines += [
                    "",
                    f"Paired differences (planner - {REFERENCE}) over the pairs both finished: "
                    "mean ± 95 % t interval, p-values of the paired t-test / Wilcoxon "
                    "signed-rank test.",
                    "",
                    "| metric | " + " | ".join(others) + " |",
                    "| --- | " + " | ".join("---" for _ in others) + " |",
                ]
                for m in METRICS:
                    cells = []
                    for p in others:
                        r = paired(table[p][m], table[REFERENCE][m])
                        cells.append(
                            f"{fmt_ci(r['mean'], r['half'])} (p {p_text(r['p_t'])} / "
                            f"{p_text(r['p_wilcoxon'])})"
                        )
                    lines.append(f"| {m} | " + " | ".join(cells) + " |")
            lines.append("")
    lines += [
        "## Cost of a run",
        "",
        "Per planner over all scenes and modes: the median wall time of a run, of which compile "
        "(tracing, lowering and compiling, from jax.monitoring; with the persistent cache warm "
        "it is the tracing and lowering left) and run; runs that compiled anything the cache "
        "did not hold; the median of the runs' median tick. The 10 Hz budget: the runs with a "
        "planning call longer than one tick (0.1 s), and such calls in all runs together "
        "(`ticks_late`; with `--latency measured` each one delayed its plan).",
        "",
        "| planner | runs | wall s | compile s | run s | runs compiling | tick ms "
        "| runs with a late tick | late ticks |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for p in planners:
        rs = [r for r in ok if r["planner"] == p]
        if not rs:
            continue

        def med(key, rs=rs):
            v = np.array([metric_value(r, key) for r in rs])
            v = v[np.isfinite(v)]
            return float(np.median(v)) if v.size else math.nan

        compiling = sum(1 for r in rs if (r.get("compiles") or 0) > 0)
        late = [int(float(r["ticks_late"])) for r in rs if r.get("ticks_late") not in (None, "")]
        late_runs = f"{sum(v > 0 for v in late)} / {len(late)}" if late else "–"
        lines.append(
            f"| {p} | {len(rs)} | {fmt_ci(med('wall_s'))} | {fmt_ci(med('compile_s'))} | "
            f"{fmt_ci(med('run_s'))} | {compiling} | {fmt_ci(med('tick_ms_median'))} | "
            f"{late_runs} | {sum(late) if late else '–'} |"
        )
    lines.append("")
    lines += identical_trajectories(ok, scene_list, modes, planners)
    if errors:
        lines += ["## Errors", ""]
        counts = collections.Counter((r["planner"], r["error"]) for r in errors)
        for (p, e), n in sorted(counts.items()):
            lines.append(f"- {p} ({n} runs): {e}")
        lines.append("")
    return "\n".join(lines)


def identical_trajectories(ok: list[dict], scenes, modes, planners) -> list[str]:
    """The summary's section on runs of two planners that drove the same trajectory (the same
    ``trajectory_sha``) on the same pair and seed: per scene, pedestrian mode and pair of
    planners, how many of the pairs both finished were identical (only the pairs of planners
    with at least one)."""
    sha = {
        (r["scene"], r["pedestrians"], r["planner"], int(r["pair"]), int(r["seed"])): r.get(
            "trajectory_sha"
        )
        for r in ok
        if r.get("trajectory_sha")
    }
    lines = [
        "## Identical trajectories",
        "",
        "Runs of two planners on the same pair and seed that drove the same trajectory (tick "
        "times and positions equal to 1 mm): a comparison over such runs says nothing about the "
        "two planners' differences.",
        "",
        "| scene | pedestrians | planners | identical / both finished |",
        "| --- | --- | --- | --- |",
    ]
    found = 0
    for scene in scenes:
        for mode in modes:
            units = {k[3:] for k in sha if k[0] == scene and k[1] == mode}
            for i, p in enumerate(planners):
                for q in planners[i + 1 :]:
                    both = [
                        u
                        for u in units
                        if (scene, mode, p, *u) in sha and (scene, mode, q, *u) in sha
                    ]
                    same = sum(sha[(scene, mode, p, *u)] == sha[(scene, mode, q, *u)] for u in both)
                    if same:
                        found += 1
                        lines.append(f"| {scene} | {mode} | {p} = {q} | {same} / {len(both)} |")
    if not found:
        lines.append("| – | – | no two planners drove an identical trajectory | – |")
    return lines + [""]


def write_summary(out_dir: Path) -> Path:
    """``out_dir/summary.md`` rendered from ``out_dir/results.csv``."""
    out_dir = Path(out_dir)
    path = out_dir / "summary.md"
    path.write_text(summarize(read_results(out_dir / "results.csv")))
    return path


def ade_figures(
    scene_names: Sequence[str], data_dir: str | None, window: float | None = None
) -> dict:
    """How far reactive people with no robot stray from their recordings, per scene
    (:func:`planner.sim.pedestrians.reactive_ade` over the whole recording, or its first
    ``window`` seconds): ``{"window_s": window, "scenes": [{"scene", "people", "ticks", "ade",
    "p95", "fde"}, ...]}``, the data ``reactive_ade.json`` holds and :func:`ade_markdown`
    renders."""
    rows = []
    for name in scene_names:
        scene = load_scene(name, data_dir)
        t0 = scene.crowd.t_first
        t1 = None if window is None else t0 + window
        r = reactive_ade(scene, t0, t1)
        rows.append({"scene": name, **{k: r[k] for k in ("people", "ticks", "ade", "p95", "fde")}})
    return {"window_s": window, "scenes": rows}


def ade_markdown(doc: dict) -> str:
    """The Markdown table of :func:`ade_figures`' document."""
    window = doc["window_s"]
    lines = [
        "# Reactive pedestrians without a robot: distance to their recordings",
        "",
        "The social force people of `--pedestrians reactive` (method §14) with no robot, over "
        + ("the whole recording" if window is None else f"the first {window:g} s")
        + " of each scene, compared with their recorded positions at every 0.1 s tick: ADE "
        "(mean over person-ticks), its 95th percentile, and FDE (the displacement at each "
        "track's last tick). Written by `hrnav benchmark --pedestrian-ade FILE` (the figures "
        "in `FILE` with the suffix `.json`, which `hrnav results` renders this table from).",
        "",
        "| scene | people | ticks | ADE (m) | p95 (m) | FDE (m) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in doc["scenes"]:
        lines.append(
            f"| {r['scene']} | {r['people']} | {r['ticks']} | {r['ade']:.3f} | {r['p95']:.3f} | "
            f"{r['fde']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def ade_table(scene_names: Sequence[str], data_dir: str | None, window: float | None = None) -> str:
    """A Markdown table of how far reactive people with no robot stray from their recordings,
    per scene (:func:`ade_figures` rendered by :func:`ade_markdown`)."""
    return ade_markdown(ade_figures(scene_names, data_dir, window))


def main_log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)
