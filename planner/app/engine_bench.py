"""Engine benchmarks of method §13, as ratios against baselines timed in the same run.

Every baseline is written as its own users would write it, and every ratio is timed
interleaved with its baseline (wall time; the process CPU time beside it, which a loaded
machine disturbs less). ``python -m planner.app.engine_bench [--json FILE] [--quick]`` prints:

- ``pdi_sm_f32_vs_numpy``: batched SM edge costs (float32, 200,000 segments x 5 humans,
  ds = 0.1 m, union, the eager gated ``edge_costs``) against the vectorised NumPy/SciPy
  reference that gates first and evaluates only the gated pairs' points, in float32 with the
  two-``ndtr`` form (:func:`hrdanger.reference.edge_costs_sm_gated`), as a throughput ratio
  (target >= 20). The dense float64 reference (:func:`hrdanger.reference.edge_costs_sm`) is the
  accuracy oracle (``pdi_sm_f32_max_abs_err_vs_numpy``).
- ``pdi_sm_f32_vs_erf_roofline``: the same call against the erf roofline (:func:`erf_sum`, a
  jitted ``sum(erf(x))``: the arithmetic of one ``erf`` a value, no output array) over as many
  float32 values as the points the engine evaluates (the gated pairs' sample points); the dense edge
  cost kernel (every pair, the path under ``jit``) against ``erf`` over all the batch's points
  is ``pdi_sm_f32_dense_kernel_vs_erf_roofline``. Reported, no target: the gated call also
  gates every pair and sorts the gated ones, work the roofline does not count.
- ``pdi_sm_dense_odd_vs_even``: the dense path on one segment fewer (an odd batch) over its
  time on the even one: about 1 (before the engine padded odd batches, 9).
- ``pdi_sm_dense_vs_numpy`` and ``pdi_sm_dense_vs_erf_roofline``: the dense path a user calls,
  ``jax.jit(hd.path_danger_index)`` on a million human-frame segments (float32, SM, lengths
  0.1-1.5 m, the default ``n_max``), against the vectorised NumPy/SciPy PDI of the same points
  (:func:`hrdanger.reference.path_danger_index_sm`, float32) and against the erf roofline
  over as many values as the segments have sample points (targets >= 20 and >= 0.5);
  ``pdi_sm_dense_vs_erf_array`` against a jitted ``erf`` that writes those values to an array,
  the roofline of earlier tables, which mostly measures its output buffer's page faults.
- GMR and GMM PDI throughput (segment-human pairs per second).
- ``em_vs_sklearn_k{3,6,9}``: 100 EM iterations on 20,000 2-D points against scikit-learn's
  ``GaussianMixture(tol=0, max_iter=100)`` from the same k-means labels, both in float64, in
  steady state (target >= 5), with the difference of their log-likelihoods; the first call,
  which compiles, is ``em_vs_sklearn_k*_first_call`` (scikit-learn's fit over JAX's first call
  with its compilation, ``em_k*_compile_s``). ``em_vs_sklearn_d{3,6}_k6``: the same at K = 6
  on 3-D and 6-D points (target >= 5 too).
- ``steady_state_compiles``: compilations during 600 edge-cost calls (a minute at 10 Hz) whose
  batch sizes change every call, after ``hrdanger.warm_up`` (target 0).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

import hrdanger as hd
from hrdanger import reference
from hrdanger.compiles import count_compilations
from hrdanger.costs import EdgeCostCache, edge_costs, warm_up
from hrdanger.costs.kernels import dense_kernel
from hrdanger.em import fit_gmm
from hrdanger.models import GMM, GMR, StochasticModel
from hrdanger.xla import cpu_info, wide_vectors_on


def _median_time(fn, repeat: int) -> float:
    return _timed([fn], repeat)[0][0]


def _timed(fns, repeat: int) -> list[tuple[float, float]]:
    """Median wall time and median process CPU time of each of ``fns``, run in turn ``repeat``
    times (interleaved, so that a load change on a shared machine hits all of them alike).

    The CPU time counts every thread of the process (XLA's included), so on an idle two-core
    machine it can exceed the wall time of a call that runs on both cores."""
    wall = [[] for _ in fns]
    cpu = [[] for _ in fns]
    for _ in range(repeat):
        for fn, w, c in zip(fns, wall, cpu):
            c0 = time.process_time()
            t0 = time.perf_counter()
            fn()
            w.append(time.perf_counter() - t0)
            c.append(time.process_time() - c0)
    return [(statistics.median(w), statistics.median(c)) for w, c in zip(wall, cpu)]


def _block(x):
    return jax.block_until_ready(x)


def cpu_description(cpuinfo: str = "/proc/cpuinfo") -> str:
    """The CPU as the benchmark tables name it: Linux's model name with the family and model
    numbers and the widest x86 vector extension, e.g. ``AMD EPYC (family 25, model 1),
    AVX2``; the platform's own name where ``cpuinfo`` does not exist or names no model.

    Why the numbers: a cloud host's model name can cover several microarchitectures
    (``AMD EPYC`` is Zen 3 without AVX-512 and Zen 4 with it), and the same code runs about
    twice as fast on one as on the other, so two tables are comparable only on the same."""
    fields = cpu_info(cpuinfo)
    name = fields.get("model name")
    if not name:
        return platform.processor() or platform.machine()
    if "cpu family" in fields and "model" in fields:
        name += f" (family {fields['cpu family']}, model {fields['model']})"
    flags = fields.get("flags", "").split()
    vector = next(
        (tag for flag, tag in (("avx512f", "AVX-512"), ("avx2", "AVX2")) if flag in flags), None
    )
    return f"{name}, {vector}" if vector else name


def machine() -> str:
    """The machine of a benchmark's figures: CPU (:func:`cpu_description`), architecture,
    cores, JAX's version and backend, and the vector width XLA compiles its CPU loops for."""
    # XLA's default width is 256 bits on x86 only; elsewhere it is the platform's own
    x86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")
    width = "512-bit" if wide_vectors_on() else ("256-bit" if x86 else "default")
    return (
        f"{cpu_description()}, {platform.machine()}, {os.cpu_count()} cores, jax "
        f"{jax.__version__} on {jax.default_backend()}, XLA {width} CPU vectors"
    )


def _segments(rng, n, lo=0.1, hi=1.5):
    """Segments in a 7 m x 14 m sidewalk with RRTX-like lengths uniform in [lo, hi]."""
    a = rng.uniform([-3.3, -10.3], [4.4, 4.3], (n, 2))
    ang = rng.uniform(-np.pi, np.pi, n)
    ln = rng.uniform(lo, hi, n)
    return a, a + ln[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)


HUMANS = np.array(
    [
        [0.0, -6.0, np.pi / 2],
        [1.5, 2.0, -np.pi / 2],
        [-1.0, -1.0, 1.2],
        [2.5, -3.0, 2.0],
        [0.5, -8.5, 1.4],
    ]
)


def _sample_counts(starts, ends, ds, n_max):
    return np.minimum(1 + np.ceil(np.linalg.norm(ends - starts, axis=-1) / ds), n_max)


@jax.jit
def erf_sum(x):
    """``sum(erf(x))`` over float32 values ``x (n,)``: the erf roofline. XLA fuses the ``erf``
    into the reduction, so the time is the arithmetic of ``n`` erfs and one read of ``x``, as
    in a kernel that evaluates its samples in registers. A jitted ``erf`` that writes an
    ``(n,)`` array instead pays for that fresh output buffer: 11-12 ms for 9.5 M points on the
    development machine against 1.9 ms summed, the difference being the page faults of 38 MB
    of new memory on every call."""
    return jnp.sum(jax.scipy.special.erf(x))


def _erf_of(n_points: int, rng, fn=erf_sum):
    """``fn`` (the erf roofline :func:`erf_sum` by default) over ``n_points`` float32 values,
    compiled: a function that times one evaluation. ``fn = jax.jit(jax.scipy.special.erf)``
    is the array form, the roofline of earlier tables, reported beside the summed one."""
    x = jnp.asarray(rng.uniform(-4, 4, n_points), jnp.float32)
    _block(fn(x))
    return lambda: _block(fn(x))


def bench_sm(n_edges: int, n_numpy: int, repeat: int, rng) -> dict:
    """Gated SM edge costs against the gated float32 NumPy reference and the erf roofline."""
    model = StochasticModel()
    ds, n_max = 0.1, 16
    starts, ends = _segments(rng, n_edges)
    f32 = np.float32
    s32, e32, h32 = (x.astype(f32) for x in (starts, ends, HUMANS))
    cache = EdgeCostCache()  # as a planner calls it
    run = lambda: _block(edge_costs(model, s32, e32, h32, ds=ds, n_max=n_max, cache=cache))  # noqa: E731
    run()

    # the points the engine evaluates: those of the (segment, human) pairs the gate passes
    n_seg = _sample_counts(starts, ends, ds, n_max)
    poly = reference.sm_region()
    gate = reference.segments_hit_convex(
        reference.to_human_frame(starts[:, None, :], HUMANS[None]),
        reference.to_human_frame(ends[:, None, :], HUMANS[None]),
        poly,
    )  # (E, H)
    n_all = int(n_seg.sum()) * len(HUMANS)
    n_gated = int(np.sum(gate * n_seg[:, None]))

    # the dense edge cost kernel (every pair: the path under jit, grad and sharding)
    args = (
        jax.tree.map(lambda x: jnp.asarray(x, f32), model),
        jnp.asarray(s32),
        jnp.asarray(e32),
        jnp.asarray(h32),
        jnp.ones(len(HUMANS), bool),
        jnp.asarray(0.25, f32),
        jnp.asarray(ds, f32),
        jnp.asarray(4.0, f32),
    )
    dense = lambda: _block(dense_kernel(*args, combine="union", n_max=n_max))  # noqa: E731
    dense()

    # baseline: the gated reference in float32, on a slice (it is the slow side)
    sn, en = s32[:n_numpy], e32[:n_numpy]
    numpy_run = lambda: reference.edge_costs_sm_gated(sn, en, h32, ds=ds, n_max=n_max)  # noqa: E731
    # accuracy against the dense float64 oracle
    _, p_ref = reference.edge_costs_sm(starts[:n_numpy], ends[:n_numpy], HUMANS, ds=ds, n_max=n_max)
    p_jax = np.asarray(run()[1][:n_numpy])
    max_err = float(np.max(np.abs(p_jax - p_ref)))

    erf_gated, erf_all = _erf_of(n_gated, rng), _erf_of(n_all, rng)
    # Each ratio's two sides are timed alternately, three times as often as the rest: the erf's
    # own time varies by half from run to run on a two-core machine (XLA spreads it over the
    # free cores), and interleaving exposes both to the same conditions.
    (t_jax, c_jax), (t_np, c_np) = _timed([run, numpy_run], max(3, repeat // 2))
    (t_jax2, c_jax2), (t_erf, c_erf) = _timed([run, erf_gated], 3 * repeat)
    (t_dense, c_dense), (t_erf_all, c_erf_all) = _timed([dense, erf_all], repeat)

    jax_rate, np_rate = n_edges / t_jax, n_numpy / t_np
    return {
        "pdi_sm_f32_vs_numpy": jax_rate / np_rate,
        "pdi_sm_f32_vs_numpy_cpu": (n_edges / c_jax) / (n_numpy / c_np),
        "pdi_sm_f32_vs_erf_roofline": t_erf / t_jax2,
        "pdi_sm_f32_vs_erf_roofline_cpu": c_erf / c_jax2,
        "pdi_sm_f32_ms": 1e3 * t_jax2,
        "pdi_sm_f32_cpu_ms": 1e3 * c_jax2,
        "pdi_sm_f32_edges_per_s": n_edges / t_jax2,
        "pdi_sm_numpy_edges_per_s": np_rate,
        "pdi_sm_sample_points": n_all,
        "pdi_sm_gated_sample_points": n_gated,
        "pdi_sm_gated_pair_share": float(gate.mean()),
        "erf_roofline_ms": 1e3 * t_erf,
        "pdi_sm_f32_dense_kernel_ms": 1e3 * t_dense,
        "pdi_sm_f32_dense_kernel_vs_erf_roofline": t_erf_all / t_dense,
        "erf_all_points_ms": 1e3 * t_erf_all,
        "pdi_sm_f32_max_abs_err_vs_numpy": max_err,
    }


def _human_frame_segments(rng, n, lo=0.1, hi=1.5):
    """Human-frame segments in front of and beside a person (``q_ln`` in [-1, 6] m, ``q_lt``
    in [-3, 3] m) with RRTX-like lengths uniform in [lo, hi] and any direction."""
    a = rng.uniform([-1.0, -3.0], [6.0, 3.0], (n, 2))
    ang = rng.uniform(-np.pi, np.pi, n)
    ln = rng.uniform(lo, hi, n)
    return a, a + ln[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)


def bench_dense_path(n_segments: int, n_numpy: int, repeat: int, rng) -> dict:
    """``jax.jit(hd.path_danger_index)`` on human-frame segments (float32, SM, the default
    ``eps``, ``ds`` and ``n_max``) against the float32 NumPy reference and the erf roofline."""
    model = StochasticModel()
    a, b = _human_frame_segments(rng, n_segments)
    a32, b32 = a.astype(np.float32), b.astype(np.float32)
    aj, bj = jnp.asarray(a32), jnp.asarray(b32)
    pdi = jax.jit(hd.path_danger_index)
    run = lambda: _block(pdi(model, aj, bj))  # noqa: E731
    run()
    an, bn = a32[:n_numpy], b32[:n_numpy]
    numpy_run = lambda: reference.path_danger_index_sm(an, bn)  # noqa: E731
    n_points = int(_sample_counts(a, b, hd.DEFAULT_DS, hd.DEFAULT_N_MAX).sum())
    erf = _erf_of(n_points, rng)
    erf_array = _erf_of(n_points, rng, jax.jit(jax.scipy.special.erf))
    max_err = float(
        np.max(
            np.abs(
                np.asarray(run())[:n_numpy]
                - reference.path_danger_index_sm(a[:n_numpy], b[:n_numpy])
            )
        )
    )
    (t_jax, c_jax), (t_np, c_np) = _timed([run, numpy_run], max(3, repeat // 2))
    (t_jax2, c_jax2), (t_erf, c_erf) = _timed([run, erf], 3 * repeat)
    (t_jax3, _), (t_erf_array, _) = _timed([run, erf_array], repeat)
    # one segment fewer: an odd batch (XLA's CPU loop over an odd length with an rsqrt is
    # scalar code; the engine pads it, numerics.even_batch)
    ao, bo = aj[:-1], bj[:-1]
    run_odd = lambda: _block(pdi(model, ao, bo))  # noqa: E731
    run_odd()
    (t_even, _), (t_odd, _) = _timed([run, run_odd], repeat)
    return {
        "pdi_sm_dense_vs_numpy": (n_segments / t_jax) / (n_numpy / t_np),
        "pdi_sm_dense_vs_numpy_cpu": (n_segments / c_jax) / (n_numpy / c_np),
        "pdi_sm_dense_vs_erf_roofline": t_erf / t_jax2,
        "pdi_sm_dense_vs_erf_roofline_cpu": c_erf / c_jax2,
        "pdi_sm_dense_ms": 1e3 * t_jax2,
        "pdi_sm_dense_cpu_ms": 1e3 * c_jax2,
        "pdi_sm_dense_segments": n_segments,
        "pdi_sm_dense_sample_points": n_points,
        "pdi_sm_dense_numpy_segments_per_s": n_numpy / t_np,
        "pdi_sm_dense_erf_ms": 1e3 * t_erf,
        "pdi_sm_dense_vs_erf_array": t_erf_array / t_jax3,
        "pdi_sm_dense_erf_array_ms": 1e3 * t_erf_array,
        "pdi_sm_dense_max_abs_err_vs_numpy_f64": max_err,
        "pdi_sm_dense_odd_ms": 1e3 * t_odd,
        "pdi_sm_dense_odd_vs_even": t_odd / t_even,
    }


def _class_gmm(k=6, seed=0):
    rng = np.random.default_rng(seed)
    means = np.c_[rng.uniform(0.5, 6.0, k), rng.normal(0, 0.6, k)]
    covs = np.array([[[0.3, 0.05 * s], [0.05 * s, 0.08]] for s in rng.uniform(-1, 1, k)])
    w = rng.dirichlet(np.ones(k))
    return GMM(
        jnp.asarray(w, jnp.float32), jnp.asarray(means, jnp.float32), jnp.asarray(covs, jnp.float32)
    )


def bench_mixtures(n_edges: int, repeat: int, rng) -> dict:
    """GMR and GMM edge costs (float32, union) through the public eager ``edge_costs``."""
    out = {}
    starts, ends = _segments(rng, n_edges)
    s32, e32, h32 = (x.astype(np.float32) for x in (starts, ends, HUMANS))
    gmm = _class_gmm()
    for name, model in (("gmr", GMR(gmm)), ("gmm", gmm)):
        cache = EdgeCostCache()
        run = lambda m=model, c=cache: _block(edge_costs(m, s32, e32, h32, n_max=16, cache=c))  # noqa: E731
        run()
        t = _median_time(run, repeat)
        out[f"pdi_{name}_f32_pairs_per_s"] = n_edges * len(HUMANS) / t
        out[f"pdi_{name}_f32_ms"] = 1e3 * t
    return out


def bench_em(n_points: int, ks, n_iter: int, repeat: int, rng, dim: int = 2) -> dict:
    """EM on ``n_points`` points of ``dim`` dimensions (nine clusters) against scikit-learn;
    keys ``em_vs_sklearn_k{K}`` in 2-D, ``em_vs_sklearn_d{dim}_k{K}`` otherwise."""
    from sklearn.cluster import KMeans
    from sklearn.mixture import GaussianMixture

    if dim == 2:
        centres = rng.uniform([0, -2], [6, 2], (9, 2))
    else:
        centres = rng.uniform(-3.0, 3.0, (9, dim))
    x = centres[rng.integers(0, 9, n_points)] + rng.normal(scale=0.3, size=(n_points, dim))
    tag = "" if dim == 2 else f"d{dim}_"
    out = {}
    for k in ks:
        labels = KMeans(k, n_init=1, random_state=np.random.RandomState(0)).fit(x).labels_
        xj, lj = jnp.asarray(x), jnp.asarray(labels)
        t0 = time.perf_counter()
        res = _block(fit_gmm(xj, k, init=lj, tol=0.0, max_iter=n_iter))
        first_s = time.perf_counter() - t0  # the first call compiles (no persistent cache)

        def sk_fit(k=k):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return GaussianMixture(
                    k, tol=0, max_iter=n_iter, init_params="kmeans", random_state=0
                ).fit(x)

        def jax_fit(xj=xj, k=k, lj=lj):
            return _block(fit_gmm(xj, k, init=lj, tol=0.0, max_iter=n_iter))

        def km_fit(k=k):
            return KMeans(k, n_init=1, random_state=np.random.RandomState(0)).fit(x)

        # scikit-learn's fit includes its k-means: time that apart and subtract it
        (t_jax, c_jax), (t_sk_all, c_sk_all), (t_km, c_km) = _timed(
            [jax_fit, sk_fit, km_fit], repeat
        )
        t_sk, c_sk = t_sk_all - t_km, c_sk_all - c_km
        sk = sk_fit()
        out[f"em_vs_sklearn_{tag}k{k}"] = t_sk / t_jax
        out[f"em_vs_sklearn_{tag}k{k}_cpu"] = c_sk / c_jax
        out[f"em_vs_sklearn_{tag}k{k}_first_call"] = t_sk / first_s
        out[f"em_{tag}k{k}_ms"] = 1e3 * t_jax
        out[f"em_{tag}k{k}_compile_s"] = first_s - t_jax
        out[f"em_{tag}k{k}_first_call_s"] = first_s
        out[f"em_{tag}k{k}_sklearn_ms"] = 1e3 * t_sk
        out[f"em_{tag}k{k}_loglik_diff"] = abs(float(res.log_likelihood) - sk.score(x))
    return out


def bench_steady_state(n_calls: int, rng) -> dict:
    """Compilations over ``n_calls`` edge-cost calls whose edge count (1..4096), number of
    humans (1..5) and poses change every call, after :func:`hrdanger.warm_up` (the documented
    warm-up: it compiles every kernel variant the configuration can need)."""
    model = StochasticModel()
    cache = EdgeCostCache()
    warm_up(model, len(HUMANS), dtype=np.float32, cache=cache)
    with count_compilations() as n:
        for _ in range(n_calls):
            m = int(rng.integers(1, 4097))
            s, e = _segments(rng, m)
            h = HUMANS[: int(rng.integers(1, 6))] + rng.normal(scale=0.05, size=3)
            edge_costs(model, s.astype(np.float32), e.astype(np.float32), h, cache=cache)
    return {"steady_state_compiles": n(), "steady_state_calls": n_calls}


def run(quick: bool = False, seed: int = 0) -> dict:
    """Run every engine benchmark and return the figures (keys as in the module docstring)."""
    rng = np.random.default_rng(seed)
    if quick:
        sizes = dict(n_edges=20_000, n_numpy=5_000, repeat=3, em_points=4_000, em_iter=20)
        dense = dict(n_segments=50_000, n_numpy=20_000)
    else:
        sizes = dict(n_edges=200_000, n_numpy=50_000, repeat=7, em_points=20_000, em_iter=100)
        dense = dict(n_segments=1_000_000, n_numpy=200_000)
    out = {"machine": machine(), "quick": quick}
    out.update(bench_sm(sizes["n_edges"], sizes["n_numpy"], sizes["repeat"], rng))
    out.update(bench_dense_path(dense["n_segments"], dense["n_numpy"], sizes["repeat"], rng))
    out.update(bench_mixtures(sizes["n_edges"], sizes["repeat"], rng))
    with jax.enable_x64(True):  # EM in float64, as scikit-learn: equal log-likelihoods
        em = (sizes["em_points"], (3, 6, 9), sizes["em_iter"], sizes["repeat"], rng)
        out.update(bench_em(*em))
        for dim in (3, 6):  # users' own features: the same fit in other dimensions, K = 6
            out.update(bench_em(*em[:1], (6,), *em[2:], dim=dim))
    out.update(bench_steady_state(60 if quick else 600, rng))
    return out


def report(figures: dict) -> str:
    """The figures one per line (their targets: ``planner.app.results.BENCH_TABLE``)."""
    lines = [f"machine: {figures.get('machine')}"]
    for key, value in figures.items():
        if key != "machine":
            val = f"{value:.4g}" if isinstance(value, float) else str(value)
            lines.append(f"{key:40s} {val}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m planner.app.engine_bench", description=__doc__.split("\n")[0]
    )
    p.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    p.add_argument(
        "--quick", action="store_true", help="small sizes (a smoke run, not the targets)"
    )
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    figures = run(quick=args.quick, seed=args.seed)
    print(report(figures))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
