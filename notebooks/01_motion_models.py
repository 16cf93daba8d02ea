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
# # 01 · Motion models and danger fields
#
# The paper (Sakcak & Bascetta, *Safe motion planning for a mobile robot navigating in
# environments shared with humans*) predicts where a walking person will be with three motion
# models and turns each prediction into a **danger index**: the probability that the person is
# within `eps` of a robot position. This notebook builds the three models through the public API
# of `hrdanger`, draws their danger fields around a walking person, and uses `jit`, `vmap` and
# `grad` on them.
#
# | model | what it predicts | method |
# |---|---|---|
# | **SM**, linear stochastic model | constant walking speed, random-walk lateral velocity | §2 |
# | **GMM**, Gaussian mixture model | a density of the positions `(p_ln, p_lt)` of paths | §3 |
# | **GMR**, Gaussian mixture regression | the lateral density given `p_ln` | §4 |
#
# Everything is in the **human frame** (method §1): origin at the person, `ln` along the walking
# direction, `lt` to the person's left. Nothing here needs the BIWI dataset: the fitted models
# ship with the package (`hd.load_models()`), and the EM demo uses synthetic paths.

# %%
import time

import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
import optax
from matplotlib.patches import Ellipse, Polygon, Rectangle

# The accuracy targets of method §13 are stated in float64; this notebook works in float64.
jax.config.update("jax_enable_x64", True)

import hrdanger as hd  # noqa: E402

plt.rcParams.update({"figure.dpi": 80, "savefig.dpi": 80, "font.size": 10})
T_START = time.perf_counter()
print("jax", jax.__version__, "| hrdanger", hd.__version__, "| devices", jax.devices())

# %% [markdown]
# ## 1. The linear stochastic model (SM, method §2)
#
# Longitudinally the person walks at a constant `v_ln = 1.2 m/s`; laterally the state
# `x_lt = [p_lt, v_lt]` follows `x_lt(k+1) = A x_lt(k) + G w(k)` with `A = [[1, dt], [0, 1]]`
# (the paper prints a 0 in the top-left corner: an erratum), `dt = 0.1 s` and
# `w ~ N(0, sigma2_lt = 0.5)`. The covariance recursion `Sigma(k+1) = A Sigma(k) A^T + Sigma_w`
# has the closed form
#
# `sigma_p^2(k) = dt^4 sigma2_lt (k-1) k (2k-1) / 6`,  `k(p_ln) = p_ln / (v_ln dt)`,
#
# so the lateral density at longitudinal position `p_ln` is `N(p_lt; 0, sigma_p^2(p_ln))`
# (paper eq. pdf_lat_gauss), floored at `var_min`. The model is a JAX pytree whose fields are its
# parameters. `hd.load_models()` also holds an SM calibrated on BIWI ETH (method §6): there the
# data chose an initial lateral-velocity variance `sigma2_v0` (a heading error, variance growing
# as `(k dt)^2`) over the paper's noise `sigma2_lt`, which it drove to about zero.

# %%
models = hd.load_models()
sm = hd.StochasticModel()  # the paper's parameters
sm_cal = models["sm_calibrated"]
print(sm)
print(
    "calibrated on ETH:",
    {f: float(getattr(sm_cal, f)) for f in ("v_ln", "sigma2_lt", "sigma2_v0")},
)

# The closed form agrees with the covariance recursion at every integer step (method §2).
rec = hd.covariance_recursion(sm, 40)[:, 0, 0]
k = np.arange(41)
closed = np.asarray(sm.position_variance_steps(jnp.asarray(k, float)))
print("max |closed form - recursion| over k = 0..40:", np.max(np.abs(closed - rec)))

# %% [markdown]
# ## 2. GMM and GMR fitted by EM (method §3, §4)
#
# The data-driven models start from paths in the human frame: windows of 4.8 s that start at
# the origin heading along `+ln` (method §9), split into three classes by their final lateral
# offset — straight (S, `|p_lt(end)| < 0.5 m`), rightward (R) and leftward (L). Here we make
# synthetic paths of that kind (a walking speed around 1.3 m/s, a quadratic lateral drift to a
# random final offset, a little noise), drop time, and fit one GMM per class with `hd.fit_gmm`:
# EM in the log domain, initialised from k-means (Calinon 2007). EM never decreases the
# likelihood; the history shows it.

# %%
from hrdanger.datasets.preprocess import CLASS_NAMES, classify_paths  # noqa: E402

rng = np.random.default_rng(0)
T_PATH, DT_PATH = 4.8, 0.1
tau = np.arange(0.0, T_PATH + 1e-9, DT_PATH)  # 49 samples per path


def synthetic_paths(n_paths, offset_range, rng):
    """(n_paths, 49, 2) human-frame paths ending at a lateral offset drawn from offset_range."""
    v = np.clip(rng.normal(1.3, 0.15, n_paths), 0.8, 1.8)
    end = rng.uniform(*offset_range, n_paths)
    p_ln = v[:, None] * tau
    p_lt = end[:, None] * (tau / T_PATH) ** 2 + rng.normal(0.0, 0.02, (n_paths, tau.size))
    p_lt[:, 0] = 0.0
    return np.stack([p_ln, p_lt], -1)


n_per_class = 40  # the same number per class: one compiled EM serves all three fits
paths = np.concatenate(
    [
        synthetic_paths(n_per_class, r, rng)
        for r in [(-0.3, 0.3), (-1.8, -0.7), (0.7, 1.8)]  # S, R, L
    ]
)
labels = classify_paths(paths)  # method §9's rule recovers the classes
counts = np.bincount(labels, minlength=3)
print("paths per class", dict(zip(CLASS_NAMES, counts.tolist())))

K = 4
fits = {}
for c, name in enumerate(CLASS_NAMES):
    xi = paths[labels == c, 1:].reshape(-1, 2)  # time dropped; the origin point left out
    fits[name] = hd.fit_gmm(xi, K, key=jax.random.PRNGKey(c), max_iter=300, tol=1e-6)
    r = fits[name]
    print(
        f"class {name}: n = {xi.shape[0]}, EM iterations {int(r.n_iter)}, "
        f"converged {bool(r.converged)}, mean log-likelihood {float(r.log_likelihood):.4f}"
    )
    hist = np.asarray(r.history)[: int(r.n_iter)]
    assert np.all(np.diff(hist) >= -1e-12), "EM decreased the likelihood"

# %% [markdown]
# The class GMRs condition `p_lt` on `p_ln` (method §4, with the paper's errata fixed):
# `phat_lt,k = mu_lt,k + s_lnlt,k / s_ln,k^2 (p_ln - mu_ln,k)`,
# `shat_lt,k^2 = s_lt,k^2 - s_lnlt,k^2 / s_ln,k^2`, and weights `beta_k(p_ln)` the posterior of
# each component given `p_ln`. The summary path (mean `sum_k beta_k phat_k`, variance
# `sum_k beta_k^2 shat_k^2`, Calinon's, as in the paper) is what the plots and the future regions
# use. `hd.combine_gmrs` mixes the classes with weights `n_c / n` (eq. pdf_GMR_all_three) and
# `hd.combine_gmms` puts all components in one GMM with priors `eta(i) n_c / n`
# (eq. GMM_all_three). Left: the synthetic fit; right: the models fitted on BIWI ETH that ship
# with the package (the paper's Fig. 4).

# %%
gmms_syn = [fits[c].gmm for c in CLASS_NAMES]
gmr_syn = hd.combine_gmrs([hd.GMR(g) for g in gmms_syn], counts)
class_colors = {"S": "tab:green", "R": "tab:blue", "L": "tab:red"}


def draw_gmm(ax, gmm, color):
    """Component ellipses at 2 standard deviations."""
    for w, mu, cov in zip(np.asarray(gmm.weights), np.asarray(gmm.means), np.asarray(gmm.covs)):
        vals, vecs = np.linalg.eigh(cov)
        angle = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
        ax.add_patch(
            Ellipse(
                mu,
                4 * np.sqrt(vals[1]),
                4 * np.sqrt(vals[0]),
                angle=angle,
                fc=color,
                ec=color,
                alpha=0.15 + 0.5 * w,
            )
        )


p_ln_axis = jnp.linspace(0.0, 6.5, 200)
# One compiled summary path per component count (eager calls would compile op by op).
gmr_mean_var = jax.jit(lambda gmm, p_ln: hd.GMR(gmm).mean_var(p_ln))
fig, axes = plt.subplots(1, 2, figsize=(11, 5.4))
sources = [
    ("synthetic paths, fitted here", {c: fits[c].gmm for c in CLASS_NAMES}, paths, labels),
    (
        "BIWI ETH, committed fit (hd.load_models)",
        {c: models[f"gmm_{c}"] for c in CLASS_NAMES},
        None,
        None,
    ),
]
for ax, (title, class_gmms, pths, labs) in zip(axes, sources):
    for c, name in enumerate(CLASS_NAMES):
        col = class_colors[name]
        if pths is not None:
            for p in pths[labs == c][:15]:
                ax.plot(p[:, 0], p[:, 1], color=col, lw=0.5, alpha=0.4)
        draw_gmm(ax, class_gmms[name], col)
        mean, var = gmr_mean_var(class_gmms[name], p_ln_axis)
        ax.plot(p_ln_axis, mean, color=col, lw=2, label=f"GMR mean, class {name}")
        ax.fill_between(p_ln_axis, mean - np.sqrt(var), mean + np.sqrt(var), color=col, alpha=0.15)
    ax.set(title=title, xlabel="p_ln (m)", xlim=(0, 6.5), ylim=(-3, 3), aspect="equal")
axes[0].set_ylabel("p_lt (m)")
axes[1].legend(loc="lower left", fontsize=8)
fig.suptitle("Class GMMs (2-sigma ellipses) and GMR mean +- 1 sigma (Calinon variance)")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## 3. Danger fields around a walking person (method §5)
#
# For a robot position `q = (q_ln, q_lt)` in the human frame and `eps = 0.25 m` (half a
# shoulder width):
#
# - `DI_SM(q) = P(|p_lt - q_lt| <= eps | p_ln = q_ln)` under the SM (eq. DI_lin_sto_model), an
#   erf difference; zero behind the person;
# - `DI_GMR(q)`, the same interval under the GMR density, a `beta`-weighted sum of erf
#   differences (eq. DI_GMR);
# - `DI_GMM(q)`, the mass of the bivariate GMM density over the box `[q_ln +- eps] x
#   [q_lt +- eps]` (eq. DI_GMM), by Gauss-Legendre along `ln` with the exact conditional mass
#   inside. This is a probability about *where along its whole path* the person is, not about its
#   position when it reaches `q_ln`, so its values are an order of magnitude smaller: each panel
#   has its own colour scale.
#
# On top, the **future position region** `R` of method §5 (`hd.future_region`, horizon 4 s): the
# convex hull of the positions within 3 standard deviations of the mean lateral position, for
# `p_ln` in `[0, v_ln T_R]`. The planner computes a segment's danger only where it meets `R`.
# `hd.danger_index` over a 151 x 121 grid is one `jit`-compiled call per model.

# %%
danger_jit = jax.jit(hd.danger_index)
region_jit = jax.jit(hd.future_region)

ln = np.linspace(-1.5, 6.5, 161)
lt = np.linspace(-3.0, 3.0, 121)
grid = jnp.asarray(np.stack(np.meshgrid(ln, lt), -1))  # (121, 161, 2) human-frame points
field_models = {
    "SM (paper parameters)": sm,
    "GMR (class-weighted, BIWI ETH)": models["gmr"],
    "GMM (combined, BIWI ETH)": models["gmm"],
}
pose0 = jnp.zeros(3)  # a person at the origin walking along +x: world frame = human frame


def draw_person(ax, color="lime"):
    """The person's 0.3 m x 0.5 m rectangle (method §8) and its walking direction."""
    ax.add_patch(Rectangle((-0.15, -0.25), 0.3, 0.5, fc="none", ec=color, lw=1.5))
    ax.annotate("", (1.0, 0), (0, 0), arrowprops=dict(arrowstyle="-|>", color=color, lw=1.5))


fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
for ax, (name, model) in zip(axes, field_models.items()):
    di = np.asarray(danger_jit(model, grid))
    im = ax.imshow(di, origin="lower", extent=[ln[0], ln[-1], lt[0], lt[-1]], cmap="magma", vmin=0)
    region = np.asarray(region_jit(model, pose0))
    ax.add_patch(Polygon(region, closed=True, fc="none", ec="cyan", lw=1.5, ls="--"))
    draw_person(ax)
    ax.set(
        title=name, xlabel="q_ln (m)", ylabel="q_lt (m)", xlim=(ln[0], ln[-1]), ylim=(lt[0], lt[-1])
    )
    fig.colorbar(im, ax=ax, shrink=0.8, label="danger index")
axes[0].plot([], [], "c--", label="future region R (4 s)")
axes[0].legend(loc="upper left", fontsize=8, facecolor="0.3", labelcolor="white")
fig.tight_layout()
plt.show()

# %% [markdown]
# The SM's field is a narrow wedge that is exactly zero behind the person and near one just in
# front of it (its variance starts at zero: the paper's certain initial state); the GMR's is
# data-driven, wider near the person, and lets the person drift sideways; the GMM's is the density
# of the whole path, highest where the paths bunch together.
#
# ## 4. `jit`, `vmap`, `grad`
#
# Models are pytrees and every engine function is pure, so JAX transformations compose with
# them. **`vmap` over models**: a batch of SMs with different lateral noise `sigma2_lt`, each
# evaluated along the walking line `q_lt = 0.3 m` — one call, no Python loop.

# %%
sigma2s = jnp.array([0.1, 0.25, 0.5, 1.0, 2.0])
line = jnp.stack([jnp.linspace(0.0, 6.0, 200), jnp.full(200, 0.3)], -1)
di_batch = jax.jit(jax.vmap(lambda s2: hd.danger_index(hd.StochasticModel(sigma2_lt=s2), line)))(
    sigma2s
)
print("danger along the line for a batch of models:", di_batch.shape)

# vmap over people: the danger at one robot position from 1000 random human poses.
poses = jax.random.uniform(
    jax.random.PRNGKey(1),
    (1000, 3),
    minval=jnp.array([-3.0, -3.0, -np.pi]),
    maxval=jnp.array([3.0, 3.0, np.pi]),
)
robot = jnp.array([0.5, 0.2])
di_people = jax.jit(jax.vmap(lambda p: hd.danger_index(sm, hd.to_human_frame(robot, p))))(poses)
print(f"1000 people: {int(jnp.sum(di_people > 0.01))} put a danger above 0.01 on the robot")

fig, ax = plt.subplots(figsize=(6.5, 3))
for s2, row in zip(sigma2s, di_batch):
    ax.plot(line[:, 0], row, label=f"sigma2_lt = {float(s2):g}")
ax.set(xlabel="q_ln (m)", ylabel="DI_SM at q_lt = 0.3 m", title="vmap over a batch of SMs")
ax.legend(fontsize=8, loc="upper right")
fig.tight_layout()
plt.show()

# %% [markdown]
# **`grad` through the path danger.** The planner's edge cost is `|b - a| (1 + PDI)`
# (eq. cost_func, method §7), where for SM and GMR `PDI = sum_i DI(x_i)` over points `ds = 0.1 m`
# apart along the segment (eq. PDI_lin_sto_model) and for the GMM it is the line integral of the
# density (eq. PDI_GMM, in closed form). Summed over the segments of a polyline this is a smooth
# function of the waypoints, so gradient descent (Adam, from `optax`) on the interior waypoints
# pushes a path that runs along a person's walking line out of its danger field, while the
# length term keeps it short. The end points stay fixed; the person stands at `(0, 0)` heading
# along `+x`, a little off the path. The whole descent (300 steps) is one `jit`-compiled
# `lax.scan`.

# %%
A = jnp.array([-1.0, 0.5])
B = jnp.array([6.0, 0.1])
n_inner = 14
inner0 = A + (B - A) * jnp.linspace(0.0, 1.0, n_inner + 2)[1:-1, None]


def polyline_cost(inner, model):
    """sum over segments of |b - a| (1 + PDI(a, b)) in the person's frame (method §5, §7)."""
    w = jnp.concatenate([A[None], inner, B[None]])
    a, b = w[:-1], w[1:]
    pdi = hd.path_danger_index(model, hd.to_human_frame(a, pose0), hd.to_human_frame(b, pose0))
    return jnp.sum(jnp.linalg.norm(b - a, axis=-1) * (1.0 + pdi))


# A decaying step lets the descent settle despite the piecewise-constant number of sample points.
optimizer = optax.adam(optax.cosine_decay_schedule(0.08, 300))


@jax.jit
def descend(model, inner):
    def step(carry, _):
        x, state = carry
        cost, g = jax.value_and_grad(polyline_cost)(x, model)
        updates, state = optimizer.update(g, state, x)
        return (optax.apply_updates(x, updates), state), (cost, x)

    _, (costs, xs) = jax.lax.scan(step, (inner, optimizer.init(inner)), None, length=300)
    return costs, xs


descended = {name: descend(field_models[name], inner0) for name in list(field_models)[:2]}
# The first cost of each descent is the straight path's; the GMM's is evaluated on its own.
gmm_name = list(field_models)[2]
straight_pdi = {name: float(c[0]) for name, (c, _) in descended.items()}
straight_pdi[gmm_name] = float(jax.jit(polyline_cost)(inner0, field_models[gmm_name]))
straight_pdi = {k: v - float(jnp.linalg.norm(B - A)) for k, v in straight_pdi.items()}
print(
    "length-weighted PDI of the straight path:",
    {k.split()[0]: round(v, 3) for k, v in straight_pdi.items()},
)

fig, axes = plt.subplots(1, 3, figsize=(15, 4), gridspec_kw={"width_ratios": [1, 1, 0.7]})
for ax, (name, (costs, xs)) in zip(axes[:2], descended.items()):
    model = field_models[name]
    di = np.asarray(danger_jit(model, grid))
    ax.imshow(di, origin="lower", extent=[ln[0], ln[-1], lt[0], lt[-1]], cmap="magma")
    draw_person(ax)
    for it, col in zip([0, 20, 60, 299], ["white", "tab:cyan", "gold", "lime"]):
        w = np.concatenate([np.asarray(A)[None], np.asarray(xs[it]), np.asarray(B)[None]])
        ax.plot(w[:, 0], w[:, 1], "-o", color=col, ms=3, lw=1.5, label=f"step {it}")
    ax.set(title=name, xlabel="x (m)", ylabel="y (m)", xlim=(ln[0], ln[-1]), ylim=(-2, 3))
    ax.legend(fontsize=8, loc="upper left", facecolor="0.2", labelcolor="white")
    axes[2].plot(np.asarray(costs), label=name.split()[0])
    print(f"{name}: cost {float(costs[0]):.3f} -> {float(costs[-1]):.3f}")
    for it in (60, 299):
        w = np.concatenate([np.asarray(A)[None], np.asarray(xs[it]), np.asarray(B)[None]])
        seg_len = np.linalg.norm(np.diff(w, axis=0), axis=1)
        n_points = int(np.sum(1 + np.ceil(seg_len / 0.1)))  # N per segment, method §5
        print(
            f"    step {it:3d}: cost {float(costs[it]):.3f}, length {seg_len.sum():.3f} m, "
            f"{n_points} sample points"
        )
axes[2].set(
    xlabel="gradient step", ylabel="path cost  sum |b-a| (1 + PDI)", title="cost during the descent"
)
axes[2].legend()
fig.tight_layout()
plt.show()

# %% [markdown]
# The SM bends the path away from its widening wedge, more strongly further ahead where the
# wedge is wide; the GMR keeps a wider berth near the person, where its band is wider than the
# SM's. The number of sample points `N = 1 + ceil(|b - a| / ds)` of a segment is piecewise
# constant in its end points, so the cost jumps by about one point's danger whenever a segment
# crosses a multiple of `ds`, and the gradient does not see the jumps. Once the path has settled
# the descent keeps trading length between segments; the GMR path gains sample points at almost
# the same length (printed above) and its cost creeps back up although every step follows the
# gradient. A planner, which only evaluates given segments, is not affected; an optimiser of
# waypoints would want a fixed `N` per segment or the GMM's exact line integral.
#
# The GMM's path danger is a line integral of a density rather than a sum of probabilities at
# 0.1 m spacing, so on the same straight path it is more than an order of magnitude smaller
# (printed above): with the same cost formula `|b - a| (1 + PDI)` a GMM planner trades much less
# length for safety than an SM or GMR planner.

# %%
print(f"notebook ran in {time.perf_counter() - T_START:.1f} s")
