"""Engine benchmarks of method §13, as ratios against baselines timed in the same run.

``python -m planner.app.engine_bench [--json FILE] [--quick]`` prints:

- ``pdi_sm_f32_vs_numpy``: batched SM edge costs (float32, 200,000 segments x 5 humans,
  ds = 0.1 m, union) against the vectorised NumPy/SciPy reference of the same formulas
  (:func:`hrdanger.reference.edge_costs_sm`), as a throughput ratio (target >= 20).
- ``pdi_sm_f32_vs_erf_roofline``: the same kernel against a jitted ``erf`` over as many float32
  values as the batch has sample points (target >= 0.5).
- GMR and GMM PDI throughput (segment-human pairs per second).
- ``em_vs_sklearn_k{3,6,9}``: 100 EM iterations on 20,000 points against scikit-learn's
  ``GaussianMixture(tol=0, max_iter=100)`` from the same k-means labels, both in float64
  (compile time apart; target >= 5), with the difference of their log-likelihoods.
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

from hrdanger import reference
from hrdanger.compiles import count_compilations
from hrdanger.costs import EdgeCostCache, edge_costs, warm_up
from hrdanger.costs.kernels import dense_kernel
from hrdanger.em import fit_gmm
from hrdanger.models import GMM, GMR, StochasticModel


def _median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _median_times(fns, repeat: int) -> list[float]:
    """Median wall time of each of ``fns``, run in turn ``repeat`` times (interleaved)."""
    times = [[] for _ in fns]
    for _ in range(repeat):
        for fn, ts in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return [statistics.median(ts) for ts in times]


def _block(x):
    return jax.block_until_ready(x)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    return f"{cpu}, {os.cpu_count()} cores, jax {jax.__version__} on {jax.default_backend()}"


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


def bench_sm(n_edges: int, n_numpy: int, repeat: int, rng) -> dict:
    model = StochasticModel()
    ds, n_max = 0.1, 16
    starts, ends = _segments(rng, n_edges)
    mask = np.ones(len(HUMANS), bool)
    f32 = jnp.float32
    args = (
        jax.tree.map(lambda x: jnp.asarray(x, f32), model),
        jnp.asarray(starts, f32),
        jnp.asarray(ends, f32),
        jnp.asarray(HUMANS, f32),
        jnp.asarray(mask),
        jnp.asarray(0.25, f32),
        jnp.asarray(ds, f32),
        jnp.asarray(4.0, f32),
    )
    dense = lambda: _block(dense_kernel(*args, combine="union", n_max=n_max))  # noqa: E731
    dense()
    t_dense = _median_time(dense, repeat)
    s32, e32, h32 = (x.astype(np.float32) for x in (starts, ends, HUMANS))
    cache = EdgeCostCache()  # as a planner calls it
    run = lambda: _block(edge_costs(model, s32, e32, h32, ds=ds, n_max=n_max, cache=cache))  # noqa: E731
    run()

    # same formulas in NumPy/SciPy (float64, on a slice: it is the slow side)
    s_np, e_np = starts[:n_numpy], ends[:n_numpy]
    t_np = _median_time(
        lambda: reference.edge_costs_sm(s_np, e_np, HUMANS, ds=ds, n_max=n_max), max(1, repeat // 3)
    )
    _, p_ref = reference.edge_costs_sm(s_np, e_np, HUMANS, ds=ds, n_max=n_max)
    p_jax = np.asarray(run()[1][:n_numpy])
    max_err = float(np.max(np.abs(p_jax - p_ref)))

    # erf roofline: one jitted erf per sample point of the batch
    n_pts = int(np.sum(np.minimum(1 + np.ceil(np.linalg.norm(ends - starts, axis=1) / ds), n_max)))
    n_pts *= len(HUMANS)
    x = jnp.asarray(rng.uniform(-4, 4, n_pts), f32)
    erf = jax.jit(jax.scipy.special.erf)
    _block(erf(x))
    # The two timed alternately, three times as often as the rest: the erf's own time varies
    # by half from run to run on a two-core machine (XLA spreads it over the free cores), and
    # interleaving exposes both to the same conditions.
    t_jax, t_erf = _median_times([run, lambda: _block(erf(x))], 3 * repeat)

    jax_rate = n_edges / t_jax
    np_rate = n_numpy / t_np
    return {
        "pdi_sm_f32_vs_numpy": jax_rate / np_rate,
        "pdi_sm_f32_vs_erf_roofline": t_erf / t_jax,
        "pdi_sm_f32_ms": 1e3 * t_jax,
        "pdi_sm_f32_dense_kernel_ms": 1e3 * t_dense,
        "pdi_sm_f32_dense_vs_erf_roofline": t_erf / t_dense,
        "pdi_sm_numpy_edges_per_s": np_rate,
        "pdi_sm_f32_edges_per_s": jax_rate,
        "pdi_sm_sample_points": n_pts,
        "erf_roofline_ms": 1e3 * t_erf,
        "pdi_sm_f32_max_abs_err_vs_numpy": max_err,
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


def bench_em(n_points: int, ks, n_iter: int, repeat: int, rng) -> dict:
    from sklearn.cluster import KMeans
    from sklearn.mixture import GaussianMixture

    centres = rng.uniform([0, -2], [6, 2], (9, 2))
    x = centres[rng.integers(0, 9, n_points)] + rng.normal(scale=0.3, size=(n_points, 2))
    out = {}
    for k in ks:
        labels = KMeans(k, n_init=1, random_state=np.random.RandomState(0)).fit(x).labels_
        xj, lj = jnp.asarray(x), jnp.asarray(labels)
        t0 = time.perf_counter()
        res = _block(fit_gmm(xj, k, init=lj, tol=0.0, max_iter=n_iter))
        compile_s = time.perf_counter() - t0
        t_jax = _median_time(
            lambda xj=xj, k=k, lj=lj: _block(fit_gmm(xj, k, init=lj, tol=0.0, max_iter=n_iter)),
            repeat,
        )

        def sk_fit(k=k):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return GaussianMixture(
                    k, tol=0, max_iter=n_iter, init_params="kmeans", random_state=0
                ).fit(x)

        # scikit-learn's fit includes its k-means: time that apart and subtract it
        t_km = _median_time(
            lambda k=k: KMeans(k, n_init=1, random_state=np.random.RandomState(0)).fit(x), repeat
        )
        t_sk = _median_time(sk_fit, repeat) - t_km
        sk = sk_fit()
        out[f"em_vs_sklearn_k{k}"] = t_sk / t_jax
        out[f"em_k{k}_ms"] = 1e3 * t_jax
        out[f"em_k{k}_compile_s"] = compile_s
        out[f"em_k{k}_sklearn_ms"] = 1e3 * t_sk
        out[f"em_k{k}_loglik_diff"] = abs(float(res.log_likelihood) - sk.score(x))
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
    else:
        sizes = dict(n_edges=200_000, n_numpy=20_000, repeat=7, em_points=20_000, em_iter=100)
    out = {"machine": machine(), "quick": quick}
    out.update(bench_sm(sizes["n_edges"], sizes["n_numpy"], sizes["repeat"], rng))
    out.update(bench_mixtures(sizes["n_edges"], sizes["repeat"], rng))
    with jax.enable_x64(True):  # EM in float64, as scikit-learn: equal log-likelihoods
        out.update(bench_em(sizes["em_points"], (3, 6, 9), sizes["em_iter"], sizes["repeat"], rng))
    out.update(bench_steady_state(60 if quick else 600, rng))
    return out


TARGETS = {
    "pdi_sm_f32_vs_numpy": (">=", 20.0),
    "pdi_sm_f32_vs_erf_roofline": (">=", 0.5),
    "em_vs_sklearn_k3": (">=", 5.0),
    "em_vs_sklearn_k6": (">=", 5.0),
    "em_vs_sklearn_k9": (">=", 5.0),
    "steady_state_compiles": ("<=", 0),
}


def report(figures: dict) -> str:
    lines = [f"machine: {figures.get('machine')}"]
    for key, value in figures.items():
        if key in ("machine",):
            continue
        tgt = TARGETS.get(key)
        mark = ""
        if tgt is not None:
            ok = value >= tgt[1] if tgt[0] == ">=" else value <= tgt[1]
            mark = f"   (target {tgt[0]} {tgt[1]}: {'met' if ok else 'MISSED'})"
        val = f"{value:.4g}" if isinstance(value, float) else str(value)
        lines.append(f"{key:36s} {val}{mark}")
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
