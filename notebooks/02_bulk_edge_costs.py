# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 02 · Bulk edge costs
#
# A sampling-based planner asks for the cost of thousands of graph edges at every replanning
# step. The paper's danger-aware cost of an edge from `a` to `b` is
#
# `cost(a, b) = |b - a| (1 + PDI(a, b))`   (eq. cost_func, method §7),
#
# with the path danger index `PDI` of the straight segment against the people in sensing range
# (method §5). `hd.edge_costs` computes it for `E` world-frame segments against `H` people in one
# call: each segment is moved into each person's frame, **gated** by that person's future region
# `R` (a segment that misses every region costs exactly its length), and the per-person dangers
# are combined by one of three named rules. This notebook shows the three rules side by side,
# measures the throughput in float32, and shards a batch over two (CPU) devices.
#
# The first cell asks XLA for two host devices; it must run before JAX starts.

# %%
import os

os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"

import time  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from jax.sharding import NamedSharding  # noqa: E402
from jax.sharding import PartitionSpec as P  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import PowerNorm  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

import hrdanger as hd  # noqa: E402

plt.rcParams.update({"figure.dpi": 80, "savefig.dpi": 80, "font.size": 10})
T_START = time.perf_counter()
print("jax", jax.__version__, "| default float:", jnp.zeros(()).dtype, "| devices:", jax.devices())

# %% [markdown]
# ## 1. A planner-like graph and five people
#
# The edges of a random geometric graph (nodes uniform in an 11 m x 10 m area, every pair closer
# than 0.55 m joined), as an RRT-style planner would hold, and five people: two walking side by
# side (their danger fields overlap), one walking the other way, and two crossing. The model is
# the SM with the paper's parameters (method §2); everything is float32, the planner's dtype.

# %%
models = hd.load_models()
sm = models["sm_paper"]

rng = np.random.default_rng(0)
nodes = rng.uniform([-2.0, -4.0], [9.0, 6.0], (1000, 2))
pairs = np.array(sorted(cKDTree(nodes).query_pairs(0.55)))
starts = nodes[pairs[:, 0]].astype(np.float32)
ends = nodes[pairs[:, 1]].astype(np.float32)
humans = np.array(
    [
        [-1.5, 3.0, 0.0],  # two walking side by side along +x
        [-1.5, 3.7, 0.0],
        [8.5, -2.0, np.pi],  # walking the other way
        [1.5, -3.8, 1.45],  # crossing
        [7.5, 5.8, -2.2],
    ],
    np.float32,
)
print(f"{len(starts)} edges, {len(humans)} people")

# %% [markdown]
# ## 2. Three ways to combine several people (method §5)
#
# With `DI_h(x)` the danger index of person `h` at a sample point `x` of the segment (the points
# `x_1 = a, ..., x_N = b`, `ds = 0.1 m` apart, eq. PDI_lin_sto_model):
#
# - `"union"` (the default): the probability of being near *any* of them,
#   `PDI = sum_i [1 - prod_h (1 - DI_h(x_i))]` — the paper's "normalised PDI" as method §5 reads it;
# - `"sum"`: `PDI = sum_h PDI_h`, which counts two people walking together twice;
# - `"mean"`: `sum_h PDI_h / H`, which dilutes one dangerous person by the harmless ones in range.
#
# Grey edges meet no future region (dashed): their PDI is exactly 0 and their cost their length.
# The second figure shows where `"sum"` and `"union"` differ: only where two fields overlap.

# %%
results = {}
for combine in hd.COMBINE:
    cost, pdi = hd.edge_costs(sm, starts, ends, humans, combine=combine)
    results[combine] = (np.asarray(cost), np.asarray(pdi))

pdi_u, pdi_s, pdi_m = (results[c][1] for c in ("union", "sum", "mean"))
length = np.linalg.norm(ends - starts, axis=1)
print("cost = length (1 + PDI):", np.allclose(results["union"][0], length * (1 + pdi_u), rtol=1e-6))
print("union <= sum on every edge:", bool(np.all(pdi_u <= pdi_s * (1 + 1e-5) + 1e-7)))
print("mean == sum / H:", np.allclose(pdi_m, pdi_s / len(humans), rtol=1e-5))
print(f"edges with a nonzero PDI: {np.mean(pdi_u > 0):.1%}")

regions = np.asarray(jax.jit(hd.future_region)(sm, humans))
segments = np.stack([starts, ends], axis=1)


def draw_edges(ax, values, norm, cmap, title):
    """Edges with a zero value in light grey, the others coloured (the largest drawn last)."""
    hot = values > 0
    ax.add_collection(LineCollection(segments[~hot], colors="0.85", linewidths=0.4))
    order = np.argsort(values[hot])
    lc = LineCollection(
        segments[hot][order], array=values[hot][order], cmap=cmap, norm=norm, linewidths=1.0
    )
    ax.add_collection(lc)
    for poly in regions:
        ax.fill(poly[:, 0], poly[:, 1], fc="none", ec="tab:red", ls="--", lw=0.8)
    ax.plot(humans[:, 0], humans[:, 1], "o", color="tab:red", ms=6, mec="k")
    ax.quiver(
        humans[:, 0],
        humans[:, 1],
        np.cos(humans[:, 2]),
        np.sin(humans[:, 2]),
        color="tab:red",
        angles="xy",
        scale_units="xy",
        scale=1.0,
        width=0.008,
    )
    ax.set(title=title, xlim=(-2, 9), ylim=(-4, 6), aspect="equal")
    return lc


norm = PowerNorm(0.5, vmin=0.0, vmax=float(pdi_s.max()))
fig, axes = plt.subplots(1, 3, figsize=(15, 4.9), sharey=True, layout="constrained")
for ax, combine in zip(axes, hd.COMBINE):
    lc = draw_edges(ax, results[combine][1], norm, "viridis", f'PDI, combine="{combine}"')
    ax.set_xlabel("x (m)")
axes[0].set_ylabel("y (m)")
fig.colorbar(lc, ax=axes, shrink=0.9, label="PDI of the edge (one colour scale)")
plt.show()

gap = pdi_s - pdi_u
fig, ax = plt.subplots(figsize=(6.5, 5.2), layout="constrained")
lc = draw_edges(
    ax,
    np.where(gap > 1e-4, gap, 0.0),
    PowerNorm(0.5, vmin=0.0, vmax=float(gap.max())),
    "magma_r",
    '"sum" minus "union": where fields overlap',
)
ax.set(xlabel="x (m)", ylabel="y (m)")
fig.colorbar(lc, ax=ax, label="PDI difference")
plt.show()

# %% [markdown]
# Where the two side-by-side walkers' fields overlap, `"sum"` counts the danger twice and
# `"union"` once; `"mean"` divides everything by the five people in range, so the lone walkers'
# fields fade too. The union is what the planner uses: it is a probability per sample point, so
# it does not grow with the number of people who share the same spot.
#
# ## 3. Throughput in float32
#
# `hd.edge_costs` on concrete inputs pads `E` and `H` to power-of-two buckets on the host (a
# planner whose batch size changes every step compiles once per bucket), gates every
# (segment, person) pair against the regions, and evaluates the danger of the gated pairs only.
# Timed here: the wall time of the whole call, `block_until_ready` on the result, median of five
# calls (three for the larger batches) after a warm-up call that compiles; random segments up to
# 1.5 m long in the same area, the same five people. The calls share an `hd.EdgeCostCache`, as a
# planner's calls do: the caller holds it and passes it to every call with the same model, and
# the region polygon and the model's copy on the device are then made once instead of every call
# (about half a millisecond of host time; the numbers are the same with or without it).


# %%
def random_segments(n, rng):
    s = rng.uniform([-2.0, -4.0], [9.0, 6.0], (n, 2))
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    e = s + rng.uniform(0.1, 1.5, n)[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    return s.astype(np.float32), e.astype(np.float32)


def median_time(fn, repeats=5):
    jax.block_until_ready(fn())  # warm-up: compiles
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - tic)
    return float(np.median(times))


sizes = {
    "SM": [1_000, 3_000, 10_000, 30_000, 100_000],
    "GMR": [1_000, 10_000, 30_000],
    "GMM": [1_000, 10_000, 30_000],
}
bench_models = {"SM": sm, "GMR": models["gmr"], "GMM": models["gmm"]}
cache = hd.EdgeCostCache()
rows = []
for name, ns in sizes.items():
    for n in ns:
        s, e = random_segments(n, np.random.default_rng(n))
        model = bench_models[name]
        t = median_time(
            lambda m=model, s=s, e=e: hd.edge_costs(m, s, e, humans, cache=cache),
            repeats=5 if n <= 10_000 else 3,
        )
        rows.append((name, n, t, n / t))
        print(f"{name:4s} E = {n:>7,d}: {1e3 * t:8.1f} ms  {n / t:>12,.0f} edges/s")

fig, ax = plt.subplots(figsize=(6.5, 3.6))
for name in sizes:
    r = [row for row in rows if row[0] == name]
    ax.loglog([x[1] for x in r], [x[3] for x in r], "o-", label=f"{name} (union, H = 5)")
ax.set(xlabel="edges per call", ylabel="edges / s", title="hd.edge_costs throughput, float32")
ax.grid(True, which="both", alpha=0.3)
ax.legend()
fig.tight_layout()
plt.show()

# %% [markdown]
# Small batches pay a fixed overhead per call (host-side padding, dispatch), so the rate grows
# with the batch until the kernels dominate. The GMR is about ten times slower than the SM: every
# sample point is a `K`-component mixture (16 components for the class-weighted model) instead of
# one Gaussian. The GMM's path danger is a closed-form line integral per (segment, person) pair
# (eq. PDI_GMM) plus a sampled correction for the union of several people. The timings were
# taken while this notebook ran, on whatever machine ran it.
#
# ## 4. The same batch sharded over two devices
#
# The edge axis is embarrassingly parallel. We place the segments on a one-axis mesh with
# `NamedSharding(mesh, P("edges"))` and keep the five people replicated. `hd.edge_costs` sees
# sharded inputs, skips the host-side padding (it would gather the batch onto one device) and
# runs its dense `jit` kernel, which keeps the sharding: each device computes the costs of its
# half of the edges, and the output comes back sharded the same way.

# %%
mesh = jax.make_mesh((2,), ("edges",))
edge_sharding = NamedSharding(mesh, P("edges"))
n_shard = 2**13
s, e = random_segments(n_shard, np.random.default_rng(7))
s_sharded = jax.device_put(s, edge_sharding)
e_sharded = jax.device_put(e, edge_sharding)
cost_sh, pdi_sh = hd.edge_costs(sm, s_sharded, e_sharded, humans)
print("input sharding: ", s_sharded.sharding)
print("output sharding:", pdi_sh.sharding)
for shard in pdi_sh.addressable_shards:
    print(
        f"  {shard.device}: edges {shard.index[0].start}..{shard.index[0].stop - 1}, "
        f"shape {shard.data.shape}"
    )

cost_ref, pdi_ref = hd.edge_costs(sm, s, e, humans)  # one device, padded and gated
print(
    "max |PDI sharded - PDI one device| =",
    float(jnp.max(jnp.abs(pdi_sh - pdi_ref))),
    f"(PDI up to {float(pdi_ref.max()):.2f}, float32)",
)
np.testing.assert_allclose(np.asarray(cost_sh), np.asarray(cost_ref), rtol=2e-5, atol=1e-5)

dev0 = jax.devices()[0]
s_one, e_one = jax.device_put(s, dev0), jax.device_put(e, dev0)
t_one = median_time(lambda: hd.edge_costs(sm, s_one, e_one, humans, pad=False), repeats=3)
t_two = median_time(lambda: hd.edge_costs(sm, s_sharded, e_sharded, humans), repeats=3)
t_gated = median_time(lambda: hd.edge_costs(sm, s, e, humans))
print(f"dense kernel, one device : {1e3 * t_one:7.1f} ms")
print(f"dense kernel, two devices: {1e3 * t_two:7.1f} ms  ({t_one / t_two:.2f}x)")
print(f"padded + gated, one device (the default for NumPy inputs): {1e3 * t_gated:7.1f} ms")

# %% [markdown]
# The numbers agree to float32 rounding. Two devices forced onto one CPU share its cores, so the
# speed-up is at most the number of idle cores (on a loaded two-core machine, little). The
# dense kernel evaluates every (segment, person) pair, the gated path only the pairs whose
# segment meets that person's region (about a third here), which is why on one CPU the default
# path beats both; sharding pays off when each device has its own cores, or its own accelerator.

# %%
print(f"notebook ran in {time.perf_counter() - T_START:.1f} s")
