"""Reverse-mode gradients of DI, PDI and edge costs against central finite differences (float64).

With respect to positions (robot points, segment end points, human poses) and to every model
parameter. Each check is a directional derivative: for a random direction ``v`` of the inputs,
``grad f . v`` against ``(f(x + h v) - f(x - h v)) / 2h``. The points are kept away from the
places where the functions are not differentiable (a sample count ``N`` changing, a segment
entering a future region, ``q_ln = 0``, the variance floor), and that they stay away within
``+- h`` is asserted, so a disagreement is a wrong gradient, not a kink.
"""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd
from hrdanger import reference as ref

H = 1e-6
RTOL = 1e-6


def _direction(leaves, rng):
    """A random direction for a list of array leaves (symmetric for covariance leaves),
    scaled to each leaf's magnitude."""
    out = []
    for x in leaves:
        x = np.asarray(x)
        v = rng.normal(size=x.shape)
        if x.ndim >= 2 and x.shape[-1] == x.shape[-2]:
            v = 0.5 * (v + np.swapaxes(v, -1, -2))
        out.append(v * np.maximum(np.abs(x), 0.1) * 0.1)
    return out


def _check(f, x, rng, n_dirs=2, per_part=False):
    """``grad f . v`` equals the central difference of ``f`` along ``v`` for a few ``v``.

    ``x`` is an array or a pytree (a model); the gradient is taken over its leaves, so that a
    model's constructor never sees a gradient or a direction as parameters. With
    ``per_part``, ``x`` is a tuple and each direction moves one of its items only (every item
    checked on its own, from one gradient)."""
    leaves, treedef = jax.tree.flatten(x)
    fl = lambda ls: f(jax.tree.unflatten(treedef, ls))  # noqa: E731
    g = jax.grad(fl)(leaves)
    parts = [None]
    if per_part:
        sizes = [len(jax.tree.leaves(item)) for item in x]
        parts = [range(sum(sizes[:i]), sum(sizes[: i + 1])) for i in range(len(x))]
    for _, part in itertools.product(range(n_dirs), parts):
        v = _direction(leaves, rng)
        if part is not None:
            v = [d if i in part else np.zeros_like(d) for i, d in enumerate(v)]
        ad = sum(float(np.vdot(np.asarray(a), b)) for a, b in zip(g, v))
        up = [jnp.asarray(np.asarray(x) + H * d) for x, d in zip(leaves, v)]
        down = [jnp.asarray(np.asarray(x) - H * d) for x, d in zip(leaves, v)]
        fd = (float(fl(up)) - float(fl(down))) / (2 * H)
        assert ad == pytest.approx(fd, rel=RTOL, abs=1e-9 * max(1.0, abs(fd)))


def _models(gmm3):
    return {
        "sm": hd.StochasticModel(sigma2_v0=0.03),
        "gmr": hd.GMR(gmm3),
        "gmm": gmm3,
    }


@pytest.fixture
def points(rng):
    """Robot positions in the human frame, in front of the person (away from ``q_ln = 0``)."""
    return jnp.asarray(np.stack([rng.uniform(0.5, 4.0, 40), rng.uniform(-1.0, 1.0, 40)], -1))


@pytest.fixture
def segments(rng):
    """Human-frame segments whose sample count stays put under +-h (lengths off the ds grid)."""
    a = rng.uniform([0.3, -1.0], [3.0, 1.0], (30, 2))
    ang = rng.uniform(-np.pi, np.pi, 30)
    length = 0.1 * rng.integers(3, 15, 30) + 0.05  # midway between two N steps
    b = a + length[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    return jnp.asarray(a), jnp.asarray(b)


@pytest.mark.parametrize("kind", ["sm", "gmr", "gmm"])
def test_di_gradient_wrt_position_and_parameters(kind, gmm3, points, rng):
    model = _models(gmm3)[kind]
    w = jnp.asarray(rng.uniform(0.5, 1.5, points.shape[0]))
    _check(lambda q: jnp.sum(w * hd.danger_index(model, q)), points, rng)
    _check(lambda m: jnp.sum(w * hd.danger_index(m, points)), model, rng)


@pytest.mark.parametrize("kind", ["sm", "gmr", "gmm"])
def test_pdi_gradient_wrt_end_points_and_parameters(kind, gmm3, segments, rng):
    model = _models(gmm3)[kind]
    a, b = segments
    w = jnp.asarray(rng.uniform(0.5, 1.5, a.shape[0]))
    _check(lambda x: jnp.sum(w * hd.path_danger_index(model, x, b)), a, rng)
    _check(lambda x: jnp.sum(w * hd.path_danger_index(model, a, x)), b, rng)
    _check(lambda m: jnp.sum(w * hd.path_danger_index(m, a, b)), model, rng)


@pytest.fixture
def world(rng):
    """World segments and humans: edges well inside or well outside every future region."""
    humans = np.array([[0.0, 0.0, 0.3], [2.0, 1.0, 2.5], [1.0, -1.5, -1.2]])
    starts = rng.uniform([-2, -3], [4, 3], (200, 2))
    ang = rng.uniform(-np.pi, np.pi, 200)
    length = 0.1 * rng.integers(2, 12, 200) + 0.05
    ends = starts + length[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    return starts, ends, humans


def _gates(model, starts, ends, humans):
    poly = hd.region_polygon(model, hd.DEFAULT_HORIZON)
    return np.stack(
        [
            np.asarray(
                hd.segment_hits_polygon(
                    hd.to_human_frame(jnp.asarray(starts), jnp.asarray(h)),
                    hd.to_human_frame(jnp.asarray(ends), jnp.asarray(h)),
                    poly,
                )
            )
            for h in humans
        ]
    )


def _robust_edges(model, starts, ends, humans, d=1e-3):
    """Edges whose gate against every human is the same for end points moved by up to ``d``
    in any of eight directions, and whose ``N`` stays put (``d`` >> the finite-difference step)."""
    keep = np.ones(len(starts), bool)
    base = _gates(model, starts, ends, humans)
    for ang in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        off = d * np.array([np.cos(ang), np.sin(ang)])
        for s, e in ((starts + off, ends), (starts, ends + off), (starts + off, ends - off)):
            keep &= np.all(_gates(model, s, e, humans) == base, axis=0)
    return keep


@pytest.mark.slow  # the eager gated call's reverse pass compiles its own kernels
@pytest.mark.parametrize(
    "kind, combine", [("sm", "union"), ("sm", "sum"), ("gmr", "union"), ("gmm", "union")]
)
def test_edge_costs_gradient_wrt_segments_poses_and_parameters(kind, combine, gmm3, world, rng):
    model = _models(gmm3)[kind]
    starts, ends, humans = world
    keep = _robust_edges(model, starts, ends, humans)
    assert keep.sum() > 120
    starts, ends = jnp.asarray(starts[keep]), jnp.asarray(ends[keep])
    humans = jnp.asarray(humans)
    gated = _gates(model, starts, ends, humans).any(axis=0)
    assert 0.1 < gated.mean() < 0.9  # both costed and length-only edges
    w = jnp.asarray(rng.uniform(0.5, 1.5, starts.shape[0]))

    def total(args):
        s, e, h, m = args
        return jnp.sum(w * hd.edge_costs(m, s, e, h, combine=combine)[0])

    # one gradient of all four arguments (the eager gated call is slow to differentiate:
    # one reverse pass, not four), checked along one random direction of each argument on
    # its own (a wrong gradient fails along almost every direction); small pose moves keep
    # every edge's gate (the margin above is 1 mm; 1e-6 here)
    _check(total, (starts, ends, humans, model), rng, n_dirs=1, per_part=True)


def test_reference_gradient_oracle_agrees_on_one_segment():
    """The check itself against a hand-derivable case: a segment along the person's axis has
    ``d PDI / d q_lt = 0`` at ``q_lt = 0`` (the SM index is even in ``q_lt``)."""
    sm = hd.StochasticModel()
    a, b = jnp.array([0.5, 0.0]), jnp.array([2.45, 0.0])
    g = jax.grad(lambda x: hd.path_danger_index(sm, x, b))(a)
    assert abs(float(g[1])) < 1e-15
    n = int(1 + np.ceil(1.95 / 0.1))
    expect = ref.di_sm(np.linspace(0.5, 2.45, n), np.zeros(n)).sum()
    assert float(hd.path_danger_index(sm, a, b)) == pytest.approx(expect, abs=1e-12)
