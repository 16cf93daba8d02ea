"""Bulk world-frame edge costs: reference equivalence, gating, combinations, invariances,
dtypes, bounded compilation and sharding."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate

import hrdanger as hd
from hrdanger import reference as ref
from hrdanger.compiles import count_compilations
from hrdanger.costs import schedule

SM = hd.StochasticModel()


@pytest.fixture
def scene(rng):
    e = 3000
    starts = rng.uniform([-4, -4], [6, 6], (e, 2))
    ends = starts + rng.normal(scale=0.8, size=(e, 2))
    humans = np.array([[0.0, 0.0, 0.3], [2.0, 1.0, 2.5], [1.0, -1.5, -1.2], [3.0, 3.0, 0.0]])
    return starts, ends, humans


@pytest.mark.parametrize("combine", ["union", "sum", "mean"])
def test_sm_edge_costs_match_numpy_reference(scene, combine):
    starts, ends, humans = scene
    cost, pdi = hd.edge_costs(SM, starts, ends, humans, combine=combine)
    rcost, rpdi = ref.edge_costs_sm(starts, ends, humans, combine=combine)
    np.testing.assert_allclose(pdi, rpdi, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(cost, rcost, rtol=1e-10, atol=1e-12)
    assert 0.05 < np.mean(rpdi > 0) < 0.95  # the scene exercises both gated and costed edges


@pytest.mark.parametrize("combine", ["union", "sum", "mean"])
def test_gated_numpy_baseline_equals_the_dense_oracle(scene, combine):
    """The benchmark's baseline (gate first, two ``ndtr``) computes the oracle's numbers."""
    starts, ends, humans = scene
    rcost, rpdi = ref.edge_costs_sm(starts, ends, humans, combine=combine)
    gcost, gpdi = ref.edge_costs_sm_gated(starts, ends, humans, combine=combine)
    np.testing.assert_allclose(gpdi, rpdi, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gcost, rcost, rtol=1e-12, atol=1e-14)
    # and in float32, the engine's dtype, within float32's precision per sample point
    f = np.float32
    _, p32 = ref.edge_costs_sm_gated(
        starts.astype(f), ends.astype(f), humans.astype(f), combine=combine
    )
    assert p32.dtype == np.float32
    n = 1 + np.ceil(np.linalg.norm(ends - starts, axis=1) / 0.1)
    assert np.all(np.abs(p32 - rpdi) <= 4e-6 * n + 1e-5 * rpdi)


def test_float32_edge_costs(scene):
    starts, ends, humans = scene
    cost, pdi = hd.edge_costs(SM, starts.astype(np.float32), ends.astype(np.float32), humans)
    assert cost.dtype == jnp.float32 and pdi.dtype == jnp.float32
    _, rpdi = ref.edge_costs_sm(starts, ends, humans)
    n = 1 + np.ceil(np.linalg.norm(ends - starts, axis=1) / 0.1)
    # each of the N sample points is within 1e-6 absolute in float32
    assert np.all(np.abs(np.asarray(pdi) - rpdi) <= 2e-6 * n + 1e-5 * rpdi)


def test_per_human_pdi_and_union_of_one(scene, gmm3, gmm3_paths):
    starts, ends, humans = (x[:512] for x in scene)
    for model in (SM, hd.GMR(gmm3), *gmm3_paths):
        poly = hd.region_polygon(model, 4.0)
        a = hd.to_human_frame(jnp.asarray(starts), jnp.asarray(humans[0]))
        b = hd.to_human_frame(jnp.asarray(ends), jnp.asarray(humans[0]))
        gate = hd.segment_hits_polygon(a, b, poly)
        expect = jnp.where(gate, hd.path_danger_index(model, a, b), 0.0)
        for combine in ("union", "sum", "mean") if model is SM else ("union",):
            _, pdi = hd.edge_costs(model, starts, ends, humans[:1], combine=combine)
            np.testing.assert_allclose(pdi, expect, rtol=1e-12, atol=1e-15)


@pytest.mark.slow  # every model's kernels compile
def test_missing_every_region_costs_exactly_length(gmm3, gmm3_paths):
    # Humans walk away along +x at x <= 0; segments lie behind them.
    humans = np.array([[0.0, 0.0, 0.0], [-1.0, 2.0, 0.0]])
    starts = np.array([[-3.0, -1.0], [-2.0, 5.0], [-5.0, 0.0]])
    ends = np.array([[-3.0, 1.0], [-1.5, -4.0], [-4.0, 0.5]])
    for model in (SM, hd.GMR(gmm3), *gmm3_paths):
        for combine in hd.COMBINE:
            cost, pdi = hd.edge_costs(model, starts, ends, humans, combine=combine)
            assert np.all(np.asarray(pdi) == 0.0)
            np.testing.assert_array_equal(cost, np.linalg.norm(ends - starts, axis=1))


@pytest.mark.slow  # every model's kernels compile
def test_combinations_order(scene, gmm3, gmm3_paths):
    starts, ends, humans = scene
    for model in (SM, hd.GMR(gmm3), *gmm3_paths):
        _, u = hd.edge_costs(model, starts, ends, humans, combine="union")
        _, s = hd.edge_costs(model, starts, ends, humans, combine="sum")
        _, m = hd.edge_costs(model, starts, ends, humans, combine="mean")
        u, s, m = map(np.asarray, (u, s, m))
        assert np.all(u <= s * (1 + 1e-12) + 1e-15)  # union bound
        np.testing.assert_allclose(m, s / humans.shape[0], rtol=1e-12)
        assert np.all(u >= 0)


def test_human_mask_equals_dropping_humans(scene):
    starts, ends, humans = scene
    mask = np.array([True, False, True, False])
    _, masked = hd.edge_costs(SM, starts, ends, humans, human_mask=mask)
    _, dropped = hd.edge_costs(SM, starts, ends, humans[mask])
    np.testing.assert_allclose(masked, dropped, rtol=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    angle=st.floats(-np.pi, np.pi),
    tx=st.floats(-20, 20),
    ty=st.floats(-20, 20),
    seed=st.integers(0, 2**16),
)
def test_rigid_motion_of_world_and_humans_changes_nothing(angle, tx, ty, seed):
    rng = np.random.default_rng(seed)
    starts = rng.uniform(-3, 5, (64, 2))
    ends = starts + rng.normal(scale=1.0, size=(64, 2))
    humans = np.c_[rng.uniform(-2, 3, (3, 2)), rng.uniform(-np.pi, np.pi, 3)]
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    t = np.array([tx, ty])
    moved = np.c_[humans[:, :2] @ R.T + t, humans[:, 2] + angle]
    _, pdi = hd.edge_costs(SM, starts, ends, humans)
    _, pdi2 = hd.edge_costs(SM, starts @ R.T + t, ends @ R.T + t, moved)
    # the gate is a boolean: a segment grazing a region boundary may flip under rounding
    close = np.isclose(pdi, pdi2, rtol=1e-9, atol=1e-12)
    assert close.mean() >= 0.98
    assert np.all(close | (np.minimum(pdi, pdi2) == 0))


def test_gmm_union_is_close_to_sum_when_humans_are_apart(gmm3_paths):
    gmm_line = gmm3_paths[-1]  # the line integral's own union (the others are SM-like sums)
    starts = np.array([[0.5, -3.0], [10.5, -3.0]])
    ends = np.array([[0.5, 3.0], [10.5, 3.0]])
    humans = np.array([[-1.0, 0.0, 0.0], [9.0, 0.0, 0.0]])
    _, u = hd.edge_costs(gmm_line, starts, ends, humans, combine="union")
    _, s = hd.edge_costs(gmm_line, starts, ends, humans, combine="sum")
    np.testing.assert_allclose(u, s, rtol=1e-12)


@pytest.mark.parametrize("pdi", ["conditional", "line"])
def test_gmm_union_discounts_overlap(gmm3, pdi):
    """Two people at the same pose (the origin, heading 0: the human frame is the world's), so
    at every sample point both have the same probability p and their union is
    ``1 - (1 - p)^2 = 2 p - p^2``. The conditional index sums the per-point union over the
    ``N = 1 + ceil(L / ds)`` points (their DI from ``danger_index``); the line index is the
    closed-form line integral of each person's density (here by SciPy's ``quad``) less the
    trapezoid rule of the overlap ``p^2`` over the eps-box area, ``p = (2 eps)^2 f``."""
    gmm = dataclasses.replace(gmm3, pdi=pdi)
    a, b = np.array([1.5, -2.0]), np.array([1.5, 2.0])
    one = np.array([[0.0, 0.0, 0.0]])
    _, single = hd.edge_costs(gmm, a[None], b[None], one)
    _, both = hd.edge_costs(gmm, a[None], b[None], np.repeat(one, 2, axis=0), combine="union")
    length, n = 4.0, 41  # 1 + ceil(4 / 0.1) points
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    if pdi == "conditional":
        di = np.asarray(hd.danger_index(gmm, pts))
        want_single, want_both = di.sum(), np.sum(1.0 - (1.0 - di) ** 2)
    else:
        mix = (gmm.weights, gmm.means, gmm.covs)
        line = lambda s: ref.gmm_pdf(*mix, a + s * (b - a)) * length  # noqa: E731
        want_single = integrate.quad(line, 0.0, 1.0, epsabs=1e-14, epsrel=1e-12)[0]
        area = (2 * hd.DEFAULT_EPS) ** 2
        p = np.minimum(area * ref.gmm_pdf(*mix, pts), 1.0)
        w = np.r_[0.5, np.ones(n - 2), 0.5] / (n - 1)  # trapezoid weights in s
        want_both = 2.0 * want_single - length * np.sum(w * p**2) / area
    np.testing.assert_allclose(float(single[0]), want_single, rtol=1e-12)
    np.testing.assert_allclose(float(both[0]), want_both, rtol=1e-12)
    assert want_single < want_both < 2 * want_single  # the overlap is discounted, not all of it


def test_bucketed_shapes_bound_compilations(rng):
    humans = np.array([[0.0, 0.0, 0.3], [2.0, 1.0, 2.5]])
    for _ in range(2):  # warm the 128-edge bucket (and the 256-pair bucket)
        s = rng.uniform(-2, 2, (100, 2))
        hd.edge_costs(SM, s, s + 0.5, humans)
    with count_compilations() as n:
        for e in (70, 90, 128, 101):
            s = rng.uniform(-2, 2, (e, 2))
            hd.edge_costs(SM, s, s + 0.5, humans + rng.normal(size=3) * 0.1)
        hd.edge_costs(hd.StochasticModel(v_ln=1.4, sigma2_lt=0.7), s, s + 1, humans[:1])
    assert n() == 0


@pytest.mark.slow  # every model's kernels compile
def test_jit_vmap_grad_through_edge_costs(scene, gmm3, gmm3_paths):
    starts, ends, humans = (jnp.asarray(x[:256]) for x in scene)
    # two people, a union of several: the dense kernel's union unrolls its people, and its
    # reverse pass with them (this test took 53 s against 70 s with four, on a loaded host)
    pair = humans[:2]
    for model in (SM, hd.GMR(gmm3), *gmm3_paths):
        f = jax.jit(lambda m, s, e, h: hd.edge_costs(m, s, e, h)[0])
        np.testing.assert_allclose(
            f(model, starts, ends, pair), hd.edge_costs(model, starts, ends, pair)[0]
        )
        # the segments and, in the same call (one reverse pass), zero-length ones
        both = jnp.concatenate([starts, starts])
        g = jax.grad(lambda e, m=model, s=both: jnp.sum(hd.edge_costs(m, s, e, pair)[0]))(
            jnp.concatenate([ends, starts])
        )
        assert np.all(np.isfinite(g))
    batched = hd.edge_costs(SM, starts.reshape(4, 64, 2), ends.reshape(4, 64, 2), humans)[0]
    np.testing.assert_allclose(batched.reshape(-1), hd.edge_costs(SM, starts, ends, humans)[0])
    vm = jax.vmap(lambda h: hd.edge_costs(SM, starts, ends, h[None])[1])(humans)
    for i in range(humans.shape[0]):
        np.testing.assert_allclose(vm[i], hd.edge_costs(SM, starts, ends, humans[i : i + 1])[1])


def test_sharded_over_two_devices_gives_the_same_numbers(scene):
    if jax.device_count() < 2:
        pytest.skip("needs XLA_FLAGS=--xla_force_host_platform_device_count=2 (conftest sets it)")
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    starts, ends, humans = scene
    mesh = jax.make_mesh((2,), ("edges",))
    sh = NamedSharding(mesh, P("edges"))
    s = jax.device_put(jnp.asarray(starts[:2048], jnp.float32), sh)
    e = jax.device_put(jnp.asarray(ends[:2048], jnp.float32), sh)
    cost, pdi = hd.edge_costs(SM, s, e, humans)
    assert len(cost.sharding.device_set) == 2
    c1, p1 = hd.edge_costs(
        SM, starts[:2048].astype(np.float32), ends[:2048].astype(np.float32), humans
    )
    np.testing.assert_allclose(np.asarray(cost), np.asarray(c1), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(pdi), np.asarray(p1), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(humans=np.array([[0.0, np.nan, 0.0]])), "humans must be finite"),
        (dict(humans=np.zeros((2, 2))), r"humans must have shape \(H, 3\)"),
        (dict(eps=-0.25), "eps must be > 0"),
        (dict(combine="max"), "combine must be one of"),
        (dict(ends=np.zeros((3, 2))), "same shape"),
        (dict(starts=np.array([[np.inf, 0.0]]), ends=np.zeros((1, 2))), "starts must be finite"),
        (dict(human_mask=np.ones(3, bool)), "human_mask must have shape"),
    ],
)
def test_edge_costs_bad_input(kwargs, match):
    args = dict(starts=np.zeros((2, 2)), ends=np.ones((2, 2)), humans=np.zeros((1, 3)))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        hd.edge_costs(SM, **args)


def _models(gmm3, gmm3_paths, combine):
    """Every kernel path for ``combine``: the conditional GMM sums its DI in the loop the SM and
    GMR take, so it runs with the default union only (its own point kernel is what differs, and
    the other rules add no branch to it), the line-integral GMM with every rule (its union is
    its own code)."""
    gmms = gmm3_paths if combine == "union" else gmm3_paths[1:]
    return (SM, hd.GMR(gmm3), *gmms)


@pytest.mark.slow  # every model's kernels compile, each combine
@pytest.mark.parametrize("combine", hd.COMBINE)
def test_gated_two_pass_equals_dense_kernel(scene, gmm3, combine, gmm3_paths):
    starts, ends, humans = scene
    for model in _models(gmm3, gmm3_paths, combine):
        c1, p1 = hd.edge_costs(model, starts, ends, humans, combine=combine, gated=True)
        c2, p2 = hd.edge_costs(model, starts, ends, humans, combine=combine, gated=False)
        np.testing.assert_allclose(p1, p2, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c1, c2, rtol=1e-12, atol=1e-15)


@pytest.fixture
def crowd(rng):
    """A tight group of nine walkers: many edges meet five or more of their regions."""
    e = 1500
    starts = rng.uniform([-2, -2], [4, 4], (e, 2))
    ends = starts + rng.normal(scale=0.7, size=(e, 2))
    xy = rng.uniform(-0.8, 0.8, (9, 2))
    humans = np.c_[xy, 0.3 + rng.normal(scale=0.15, size=9)]
    return starts, ends, humans


def _region_counts(model, starts, ends, humans):
    poly = hd.region_polygon(model, 4.0)
    hits = [
        hd.segment_hits_polygon(
            hd.to_human_frame(jnp.asarray(starts), jnp.asarray(h)),
            hd.to_human_frame(jnp.asarray(ends), jnp.asarray(h)),
            poly,
        )
        for h in humans
    ]
    return np.sum(np.stack(hits), axis=0)


@pytest.mark.slow  # every model's kernels compile, each combine
@pytest.mark.parametrize("combine", hd.COMBINE)
def test_edges_meeting_many_regions_equal_dense_kernel(crowd, gmm3, combine, gmm3_paths):
    # Edges meeting 1, 2, 3-4 regions run unrolled kernels, more a looped one, and small calls
    # one kernel for both passes: every path is exercised here and must give the dense
    # kernel's numbers.
    starts, ends, humans = crowd
    for model in _models(gmm3, gmm3_paths, combine):
        count = _region_counts(model, starts, ends, humans)
        for lo, hi in ((1, 1), (2, 2), (3, 4), (5, 9)):
            assert np.sum((count >= lo) & (count <= hi)) >= 20, (model, lo, hi)
        c2, p2 = hd.edge_costs(model, starts, ends, humans, combine=combine, gated=False)
        # 1,500 edges take the two-pass path, 100 the one-pass kernel of small calls
        for n in (1500, 100):
            c1, p1 = hd.edge_costs(model, starts[:n], ends[:n], humans, combine=combine)
            np.testing.assert_allclose(p1, p2[:n], rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(c1, c2[:n], rtol=1e-12, atol=1e-15)


def test_union_of_many_humans_matches_numpy_reference(crowd):
    starts, ends, humans = crowd
    _, pdi = hd.edge_costs(SM, starts, ends, humans, combine="union")
    _, rpdi = ref.edge_costs_sm(starts, ends, humans, combine="union")
    np.testing.assert_allclose(pdi, rpdi, rtol=1e-10, atol=1e-12)


def test_pieces_cover_every_sample_of_every_gated_edge_once():
    # hand-worked: sample counts 1, 16, 17, 40 in pieces of 16; the second edge is not gated
    edge, i0, m = schedule._pieces(np.array([1, 16, 17, 40]), np.array([1, 0, 2, 1]), 16)
    np.testing.assert_array_equal(edge, [0, 2, 2, 3, 3, 3])
    np.testing.assert_array_equal(i0, [0, 0, 16, 0, 16, 32])
    np.testing.assert_array_equal(m, [1, 16, 1, 16, 16, 8])


def test_an_advanced_call_gives_the_same_numbers_and_advances_once(rng):
    # two passes (past DIRECT_CHUNKS): advance() dispatches the second pass early; a second
    # advance() and the wait do not dispatch it again; a one-pass call has nothing to advance
    e = 3000
    starts = rng.uniform(-3, 3, (e, 2)).astype(np.float32)
    ends = starts + rng.normal(scale=0.8, size=(e, 2)).astype(np.float32)
    humans = np.c_[rng.uniform(-1, 1, (5, 2)), rng.uniform(-np.pi, np.pi, 5)].astype(np.float32)
    _, want = hd.edge_costs(SM, starts, ends, humans, host=True)
    calls = []
    group = schedule.group_kernel
    try:
        schedule.group_kernel = lambda *a, **k: calls.append(1) or group(*a, **k)
        pending = hd.edge_costs_start(SM, starts, ends, humans)
        assert isinstance(pending, schedule.PendingCosts) and not calls  # gate pass only
        pending.advance()
        dispatched = len(calls)
        pending.advance()
        _, got = pending()
    finally:
        schedule.group_kernel = group
    assert dispatched > 0 and len(calls) == dispatched
    np.testing.assert_array_equal(got, want)
    small = hd.edge_costs_start(SM, starts[:100], ends[:100], humans)
    small.advance()
    np.testing.assert_array_equal(small()[1], want[:100])


def test_piece_keys_put_unrolled_buckets_longest_first_and_looped_ones_by_count():
    # hand-worked, pieces of 16, 16 humans: counts 3 and 4 share the 4-slot bucket (longest
    # piece first, whatever the count), 1 has its own, 9 and 12 are looped (count, then m)
    count = np.array([3, 4, 1, 4, 12, 9, 9, 3])
    m = np.array([2, 7, 5, 16, 3, 8, 1, 11])
    key = schedule._piece_keys(count, m, 16, 16)
    order = np.argsort(key, kind="stable")
    np.testing.assert_array_equal(order, [2, 3, 7, 1, 0, 6, 5, 4])
    # the key over piece + 1 is the slot bucket's k (unrolled) or the count (looped)
    np.testing.assert_array_equal(key // 17, [4, 4, 1, 4, 12, 9, 9, 4])
    assert set(schedule.UNROLLED_K) == {1, 2, 4, 8}  # the buckets this case was worked for


@pytest.mark.slow  # the models' kernels compile
@pytest.mark.parametrize("combine", ["union", "sum"])
def test_long_edges_in_pieces_equal_dense_kernel_and_reference(rng, gmm3, combine):
    # Edges of up to 8 m have up to the cap of 64 samples: four pieces of PIECE_SLOTS. Fourteen
    # walkers close together make most edges meet several regions, so every slot bucket
    # (the looped one too) evaluates pieces. Each piece's sum is its share of its edge's PDI.
    e = 2000
    starts = rng.uniform([-4, -4], [4, 4], (e, 2))
    ang, length = rng.uniform(-np.pi, np.pi, e), rng.uniform(0.1, 8.0, e)
    ends = starts + length[:, None] * np.c_[np.cos(ang), np.sin(ang)]
    humans = np.c_[rng.uniform(-1.0, 1.0, (14, 2)), rng.uniform(-np.pi, np.pi, 14)]
    n = np.minimum(1 + np.ceil(length / hd.DEFAULT_DS), hd.DEFAULT_N_MAX)
    assert np.sum(n > 3 * schedule.PIECE_SLOTS) > 300
    count = _region_counts(SM, starts, ends, humans)
    assert np.sum((count > max(schedule.UNROLLED_K)) & (n > schedule.PIECE_SLOTS)) > 100
    for model in (SM, hd.GMR(gmm3)):
        c1, p1 = hd.edge_costs(model, starts, ends, humans, combine=combine)
        c2, p2 = hd.edge_costs(model, starts, ends, humans, combine=combine, gated=False)
        np.testing.assert_allclose(p1, p2, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c1, c2, rtol=1e-12, atol=1e-15)
    _, rpdi = ref.edge_costs_sm(starts, ends, humans, combine=combine)
    _, pdi = hd.edge_costs(SM, starts, ends, humans, combine=combine)
    np.testing.assert_allclose(pdi, rpdi, rtol=1e-10, atol=1e-12)


@pytest.mark.slow  # the models' float32 kernels compile
def test_an_edge_costs_the_same_float32_number_in_any_batch(rng, gmm3):
    # A planner costs an edge in a small call (the one-pass kernel), in a large one (the
    # two-pass path, long edges in pieces) or densely, and compares stored costs with a
    # recomputation: every path sums in the same order (SUM_PIECE), so for the SM all agree
    # bit for bit. The GMR's K-wide conditional rounds differently in differently shaped
    # kernels (XLA's fusion of the sums over components), so it agrees to float32 rounding.
    e = 1500
    starts = rng.uniform([-3, -3], [3, 3], (e, 2)).astype(np.float32)
    ang, length = rng.uniform(-np.pi, np.pi, e), rng.uniform(0.1, 6.0, e)
    ends = (starts + length[:, None] * np.c_[np.cos(ang), np.sin(ang)]).astype(np.float32)
    humans = np.c_[rng.uniform(-1.0, 1.0, (7, 2)), rng.uniform(-np.pi, np.pi, 7)]
    humans = humans.astype(np.float32)
    assert np.sum(length > 3 * 0.1 * schedule.PIECE_SLOTS) > 200  # edges of four pieces
    for model in (SM, hd.GMR(gmm3)):
        _, big = hd.edge_costs(model, starts, ends, humans)
        _, dense = hd.edge_costs(model, starts, ends, humans, gated=False)
        small = np.concatenate(
            [
                hd.edge_costs(model, starts[i : i + 100], ends[i : i + 100], humans)[1]
                for i in range(0, e, 100)
            ]
        )
        assert big.dtype == np.float32 and np.mean(big > 0) > 0.5
        if model is SM:
            np.testing.assert_array_equal(big, small)
            np.testing.assert_array_equal(big, dense)
        else:
            np.testing.assert_allclose(big, small, rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(big, dense, rtol=1e-6, atol=1e-9)


@pytest.mark.slow  # 140,000 edges, densely too
def test_a_call_past_one_gate_chunk_holds_partial_chunks_and_gives_the_same_numbers(rng):
    # Past GATE_CHUNKS[0] edges the gated edges are grouped per gate chunk, each bucket's
    # partial chunk held for the next: every edge is still costed once, as densely.
    e = 2 * schedule.GATE_CHUNKS[0] + 7000
    starts = rng.uniform([-3, -3], [3, 3], (e, 2)).astype(np.float32)
    ang, length = rng.uniform(-np.pi, np.pi, e), rng.uniform(0.1, 3.0, e)
    ends = (starts + length[:, None] * np.c_[np.cos(ang), np.sin(ang)]).astype(np.float32)
    humans = np.c_[rng.uniform(-1.5, 1.5, (6, 2)), rng.uniform(-np.pi, np.pi, 6)]
    humans = humans.astype(np.float32)
    _, pdi = hd.edge_costs(SM, starts, ends, humans)
    _, dense = hd.edge_costs(SM, starts, ends, humans, gated=False)
    assert np.mean(pdi > 0) > 0.3
    np.testing.assert_array_equal(pdi, dense)


def test_warm_up_leaves_nothing_to_compile(rng):
    # n_max = 24 is used by no other test, so these kernels start cold in this process
    n = hd.warm_up(SM, 5, dtype=np.float32, n_max=24)
    expect = len(schedule.GATE_CHUNKS) + len(schedule.DIRECT_CHUNKS)
    # each group chunk size for every unrolled slot bucket and the looped one
    assert n == expect + (len(schedule.UNROLLED_K) + 1) * len(schedule.GROUP_CHUNKS)
    with count_compilations() as compiles:
        for e in (3, 700, 5000, 40000):
            starts = rng.uniform(-2, 2, (e, 2)).astype(np.float32)
            ends = starts + rng.normal(scale=0.8, size=(e, 2)).astype(np.float32)
            h = int(rng.integers(1, 17))
            humans = np.c_[rng.uniform(-1, 1, (h, 2)), rng.uniform(-np.pi, np.pi, h)]
            hd.edge_costs(SM, starts, ends, humans.astype(np.float32), n_max=24)
    assert compiles() == 0


def test_host_results_are_numpy_and_equal(scene):
    starts, ends, humans = scene
    cost, pdi = hd.edge_costs(SM, starts, ends, humans)
    cost_h, pdi_h = hd.edge_costs(SM, starts, ends, humans, host=True)
    assert isinstance(cost_h, np.ndarray) and isinstance(pdi_h, np.ndarray)
    np.testing.assert_array_equal(cost_h, np.asarray(cost))
    np.testing.assert_array_equal(pdi_h, np.asarray(pdi))


def test_edge_costs_start_returns_the_same_numbers_later(scene):
    starts, ends, humans = scene
    finish = hd.edge_costs_start(SM, starts, ends, humans, combine="sum")
    cost, pdi = hd.edge_costs(SM, starts, ends, humans, combine="sum", host=True)
    cost_s, pdi_s = finish()
    np.testing.assert_array_equal(cost_s, cost)
    np.testing.assert_array_equal(pdi_s, pdi)
    with pytest.raises(ValueError, match="edge_costs_start needs concrete"):
        jax.jit(lambda s: hd.edge_costs_start(SM, s, s + 1.0, humans))(jnp.asarray(starts))


@pytest.mark.parametrize("x64", [True, False], ids=["x64", "x32"])
def test_warm_up_compiles_in_the_callers_x64_mode(rng, x64):
    # `with jax.enable_x64(...)` sets the mode of its own thread; in one of the two cases it
    # differs from the global mode, which warm_up's compile threads would start with, and
    # every kernel would compile again at its first call.
    dtype, n_max = (np.float64, 20) if x64 else (np.float32, 18)  # n_max: no other test's
    with jax.enable_x64(x64):
        n = hd.warm_up(SM, 3, dtype=dtype, n_max=n_max)
        with count_compilations() as compiles:
            for e in (5, 900, 9000):
                starts = rng.uniform(-2, 2, (e, 2))
                ends = starts + rng.normal(scale=0.8, size=(e, 2))
                humans = np.c_[rng.uniform(-1, 1, (3, 2)), rng.uniform(-np.pi, np.pi, 3)]
                hd.edge_costs(SM, *(x.astype(dtype) for x in (starts, ends, humans)), n_max=n_max)
    assert n > 0
    assert compiles() == 0


def test_edge_costs_take_a_host_model_as_it_is(scene):
    # a model with NumPy leaves of the call's dtype skips the conversion; the numbers are
    # those of the same model with Python floats, bit for bit
    model = hd.StochasticModel(sigma2_v0=0.05)
    host = jax.tree.map(lambda x: np.asarray(x, np.float32), model)
    a, b, humans = (x.astype(np.float32) for x in scene)
    want = hd.edge_costs(model, a[:300], b[:300], humans, host=True)
    got = hd.edge_costs(host, a[:300], b[:300], humans, host=True)
    for w, g in zip(want, got):
        assert g.dtype == np.float32
        np.testing.assert_array_equal(g, w)
    assert np.count_nonzero(got[1]) > 20


def test_cache_gives_the_same_numbers_and_remembers_what_is_warm(scene, gmm3, gmm3_paths):
    starts, ends, humans = scene
    cache = hd.EdgeCostCache()
    for model in (SM, hd.GMR(gmm3), *gmm3_paths):
        for n in (100, 3000):  # the one-pass and the two-pass path
            c0, p0 = hd.edge_costs(model, starts[:n], ends[:n], humans, host=True)
            for _ in range(2):  # the second call takes the polygon and device arguments kept
                c1, p1 = hd.edge_costs(model, starts[:n], ends[:n], humans, host=True, cache=cache)
                np.testing.assert_array_equal(c1, c0)
                np.testing.assert_array_equal(p1, p0)
            _, pdi_s = hd.edge_costs_start(model, starts[:n], ends[:n], humans, cache=cache)()
            np.testing.assert_array_equal(pdi_s, p0)
    f32 = dict(dtype=np.float32, n_max=24)  # the kernels of test_warm_up_leaves_nothing_to_compile
    n = hd.warm_up(SM, 4, **f32, cache=cache)
    assert n > 0
    assert hd.warm_up(SM, 4, **f32, cache=cache) == 0  # warm: a lookup
    assert hd.warm_up(SM, 9, **f32, cache=cache) == 0  # 9 humans: the same 16-human bucket
    assert hd.warm_up(SM, 4, combine="sum", **f32, cache=cache) == n  # other kernels
    assert hd.warm_up(SM, 4, combine="mean", **f32, cache=cache) == 0  # the "sum" kernels
    assert hd.warm_up(SM, 4, **f32) == n  # no cache: it runs them again
    cache.clear()
    assert hd.warm_up(SM, 4, **f32, cache=cache) == n
    with pytest.raises(ValueError, match="max_entries must be >= 1"):
        hd.EdgeCostCache(max_entries=0)
