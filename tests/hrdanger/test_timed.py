"""The timed danger of method §5b (``hrdanger.timed``, ``hrdanger.costs.timed``).

References: SciPy's 2-D quadrature of the bivariate normal density over the box, SciPy's normal
CDF and tail functions, and the definitions written out with NumPy; properties of the sampling
and of the gate stated and checked.
"""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, stats

import hrdanger as hd
from hrdanger import reference as ref
from hrdanger import timed as T
from hrdanger.costs.timed import TimedEdgeCost, timed_edge_pdi_dense

EPS = 0.25


@pytest.fixture
def timed():
    """The committed calibrated SM in time (lateral spread from sigma2_v0, speed spread sigma_v)."""
    return hd.load_models()["sm_timed"]


@pytest.fixture
def paper_timed():
    """The paper's SM (random-walk lateral noise, t^1.5 growth) with a speed spread."""
    return hd.TimedStochasticModel(hd.StochasticModel(), sigma_v=0.2)


def _moments(model, tau):
    """The definition of method §5b written out from the model's parameters (not its methods):
    ``p_ln ~ N(v_ln tau, max((sigma_v tau)^2, var_min))`` and ``p_lt ~ N(0, var_lt)``, the
    lateral variance the SM's at the distance ``v_ln tau`` (the NumPy reference's closed form
    at step ``k = tau / dt``)."""
    sm, tau = model.sm, np.asarray(tau, float)
    v, var_min = float(sm.v_ln), float(sm.var_min)
    var_ln = np.maximum((float(model.sigma_v) * tau) ** 2, var_min)
    var_lt = ref.sm_variance(
        v * tau, v, float(sm.dt), float(sm.sigma2_lt), var_min, float(sm.sigma2_v0)
    )
    return v * tau, var_ln, var_lt


def _dblquad(model, q, tau, eps=EPS):
    """P(person within the eps box of q at tau): 2-D quadrature of N(mean, diag(var))."""
    mean, var_ln, var_lt = (float(x) for x in _moments(model, tau))
    dens = stats.multivariate_normal([mean, 0.0], np.diag([var_ln, var_lt]))
    val, _ = integrate.dblquad(
        lambda y, x: dens.pdf([x, y]),
        q[0] - eps,
        q[0] + eps,
        q[1] - eps,
        q[1] + eps,
        epsabs=0,
        epsrel=1e-12,
    )
    return val


@pytest.mark.parametrize("which", ["timed", "paper_timed"])
def test_timed_di_vs_dblquad(which, request):
    model = request.getfixturevalue(which)
    cases = [([1.4, 0.0], 1.0), ([1.2, 0.3], 1.0), ([2.0, -0.4], 1.5), ([0.5, 0.1], 0.4)]
    for q, tau in cases:
        expect = _dblquad(model, q, tau)
        assert expect > 1e-3  # a case where the mass is not negligible
        got = float(T.timed_danger_index(model, jnp.asarray(q), tau))
        assert got == pytest.approx(expect, rel=1e-10)


def test_timed_di_tails_keep_relative_precision(timed):
    """Far from the mean both interval masses are differences of small tail values; the
    product keeps full relative precision (SciPy's survival functions as the reference)."""
    q, tau = np.array([4.0, 1.5]), 1.0
    mean, var_ln, var_lt = (float(x) for x in _moments(timed, tau))
    sd_ln, sd_lt = np.sqrt(var_ln), np.sqrt(var_lt)
    p_ln = stats.norm.sf((q[0] - EPS - mean) / sd_ln) - stats.norm.sf((q[0] + EPS - mean) / sd_ln)
    p_lt = stats.norm.sf((q[1] - EPS) / sd_lt) - stats.norm.sf((q[1] + EPS) / sd_lt)
    expect = p_ln * p_lt
    assert 0 < expect < 1e-20
    got = float(T.timed_danger_index(timed, jnp.asarray(q), tau))
    assert got == pytest.approx(expect, rel=1e-10)


def test_timed_di_is_zero_before_the_observation(timed):
    assert float(T.timed_danger_index(timed, jnp.array([0.0, 0.0]), -0.1)) == 0.0
    # at tau = 0 the person is where they were seen (the variance floors, 1 mm)
    assert float(T.timed_danger_index(timed, jnp.array([0.0, 0.0]), 0.0)) == pytest.approx(1.0)


def _pdi_reference(model, a, b, ta, tb, eps=EPS, ds=0.1, v_ref=2.0, horizon=np.inf, n_max=64):
    """The definition with NumPy/SciPy: N = 1 + ceil(max(L, v_ref dt) / ds) samples uniformly
    in space and time, the first min(N, n_max) evaluated, rescaled by N / N_used."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = np.linalg.norm(b - a)
    n = 1 + int(np.ceil(max(length, v_ref * abs(tb - ta)) / ds))
    used = min(n, n_max)
    s = np.arange(used) / max(used - 1, 1)
    q = a + s[:, None] * (b - a)
    tau = ta + s * (tb - ta)
    mean, var_ln, var_lt = _moments(model, tau)
    sd_ln, sd_lt = np.sqrt(var_ln), np.sqrt(var_lt)
    p_ln = stats.norm.cdf((q[:, 0] + eps - mean) / sd_ln) - stats.norm.cdf(
        (q[:, 0] - eps - mean) / sd_ln
    )
    p_lt = stats.norm.cdf((q[:, 1] + eps) / sd_lt) - stats.norm.cdf((q[:, 1] - eps) / sd_lt)
    di = np.where((tau >= 0) & (tau <= horizon), p_ln * p_lt, 0.0)
    return n / used * di.sum()


def test_timed_pdi_vs_reference(timed, rng):
    for _ in range(12):
        a = rng.uniform([-1, -1.5], [4, 1.5])
        b = a + rng.uniform(-1.5, 1.5, 2)
        ta = rng.uniform(-0.5, 3.0)
        tb = ta + rng.uniform(0.0, 4.0)  # up to 81 samples: the cap and the rescaling too
        expect = _pdi_reference(timed, a, b, ta, tb, horizon=4.0)
        got = float(T.timed_path_danger_index(timed, a, b, ta, tb, horizon=4.0))
        assert got == pytest.approx(expect, rel=1e-9, abs=1e-14)


def test_timed_pdi_of_an_odd_batch_is_that_of_an_even_one(timed, rng):
    """An odd batch is padded by one copied edge (``numerics.even_batch``, as the untimed path
    index): the values are those of an even batch holding the same edges, bit for bit, with
    the times broadcast from a scalar too."""
    a = rng.uniform([-1, -1.5], [4, 1.5], (16, 2))
    b = a + rng.uniform(-1.5, 1.5, (16, 2))
    ta = rng.uniform(-0.5, 3.0, 16)
    tb = ta + rng.uniform(0.0, 4.0, 16)
    even = np.asarray(T.timed_path_danger_index(timed, a, b, ta, tb, horizon=4.0))
    odd = np.asarray(
        T.timed_path_danger_index(timed, a[:15], b[:15], ta[:15], tb[:15], horizon=4.0)
    )
    np.testing.assert_array_equal(odd, even[:15])
    one = np.asarray(T.timed_path_danger_index(timed, a, b, 1.0, 2.5))
    np.testing.assert_array_equal(
        np.asarray(T.timed_path_danger_index(timed, a[:7], b[:7], 1.0, 2.5)), one[:7]
    )


def test_timed_di_of_an_odd_batch_is_that_of_an_even_one(timed, rng):
    """The timed point index of an odd batch runs padded as two even rows (``even_batch``),
    with ``tau`` broadcast from a scalar too: the values of an even batch, to rounding.

    Bit for bit on an AVX-512 host. On an AVX2-only one (AMD Zen 3) XLA lays out the
    elementwise loops of small batches (a few dozen points) differently for each shape, and
    their ``exp`` and ``erfc`` round differently: measured up to 10 ulps, in 26 of 86,000
    points, none in batches of 1,000 or more. So 32 ulps relative, against the O(1) errors
    of a misplaced or missing item."""
    same = functools.partial(np.testing.assert_allclose, rtol=32 * np.finfo(float).eps, atol=0)
    q = rng.uniform([-1, -1.5], [4, 1.5], (16, 2))
    tau = rng.uniform(-0.5, 3.0, 16)
    even = np.asarray(T.timed_danger_index(timed, q, tau))
    for n in (15, 9, 3):
        same(np.asarray(T.timed_danger_index(timed, q[:n], tau[:n])), even[:n])
    one = np.asarray(T.timed_danger_index(timed, q, 1.5))
    same(np.asarray(T.timed_danger_index(timed, q[:7], 1.5)), one[:7])


def test_waiting_edge_cost_grows_with_its_duration(timed):
    """Waiting on the person's path, where they arrive at tau = 1 s: the index grows with the
    wait while the person is near, and an edge's cost d (1 + PDI) grows strictly."""
    q = jnp.array([1.41, 0.0])
    durations = np.array([0.2, 0.5, 0.8, 1.0, 1.5, 3.0])
    pdi = np.asarray(T.timed_path_danger_index(timed, q, q, 0.5, 0.5 + durations))
    assert np.all(np.diff(pdi) > 0)
    cost = durations * (1 + pdi)  # d = c_t dt for a waiting edge, c_t = 1 m/s
    assert np.all(np.diff(cost) > 0)

    # the paper's index of the waiting edge is that of its one point (at most 1), whatever
    # the wait: the timed one counts the seconds the person is near
    paper = float(hd.path_danger_index(timed.sm, q, q))
    assert pdi[-1] > 5 * paper


def test_a_sample_long_after_the_person_passed_costs_nothing(timed):
    """The paper's index gives the crossing of a person's path the same danger at any time;
    the timed one forgets it once the person is gone (they pass q = 1.4 m at 1 s)."""
    a, b = jnp.array([1.4, -0.5]), jnp.array([1.4, 0.5])
    meet = float(T.timed_path_danger_index(timed, a, b, 0.75, 1.25))
    late = float(T.timed_path_danger_index(timed, a, b, 10.0, 10.5))
    assert meet > 1.0
    assert late < 1e-10 * meet  # 6.7 standard deviations behind the person by then
    untimed = float(hd.path_danger_index(timed.sm, a, b))
    assert untimed > 1.0  # the paper's index: the same at any time


def test_sample_count_depends_on_duration_only_for_feasible_edges():
    """With v_ref the speed limit, every feasible edge (L <= v_ref dt) has N = 1 + ceil(v_ref
    dt / ds): waiting and walking accrue samples at the same rate per second, so standing in
    harm's way is never cheaper per second than walking through it; at the speed limit the
    spatial spacing is the paper's ds."""
    dt = np.array([0.3, 0.3, 0.3, 1.7])
    length = np.array([0.0, 0.3, 0.6, 3.4])  # waiting, 1 m/s, 2 m/s (the limit), the limit
    n = np.asarray(T.spacetime_sample_count(length, dt, 0.1, 2.0))
    np.testing.assert_array_equal(n, 1 + np.ceil(2.0 * dt / 0.1 - 1e-12))
    assert n[2] == 1 + np.ceil(0.6 / 0.1 - 1e-12)  # the paper's count at the limit


def test_spacetime_scale_of_the_untimed_models(rng):
    sm = hd.StochasticModel()
    q = jnp.array([1.0, 0.2])
    di = float(hd.danger_index(sm, q))
    pdi = float(hd.path_danger_index(sm, q, q))  # a waiting edge's spatial PDI: one point
    assert pdi == pytest.approx(di, rel=1e-15)
    scale = float(T.spacetime_scale("sm", 0.0, 1.0, 0.1, 64))
    assert scale == 21.0  # 1 + ceil(2 m/s x 1 s / 0.1 m) samples of the one point
    # at or above the reference speed the paper's PDI is unchanged
    for length, dt in ((1.0, 0.5), (1.0, 0.2), (0.0, 0.0)):
        assert float(T.spacetime_scale("sm", length, dt, 0.1, 64)) == 1.0
        assert float(T.spacetime_scale("line", length, dt, 0.1, 64)) == 1.0
    assert float(T.spacetime_scale("line", 1.0, 1.0, 0.1, 64)) == 2.0  # L_st / L
    # the GMM's default index is a sum over points: scaled as the SM's
    assert float(T.spacetime_scale("gmm", 0.0, 1.0, 0.1, 64)) == 21.0


def test_gmm_point_density_is_the_limit_of_short_edges(gmm3):
    """A line-integral GMM waiting edge costs L_st times the danger density at its point: the
    limit of the space-time PDI (L_st / L) PDI_GMM of shorter and shorter edges."""
    gmm3 = dataclasses.replace(gmm3, pdi="line")
    humans = np.array([[0.0, 0.0, 0.0], [0.5, 0.8, -0.3]])
    q = np.array([[1.5, 0.2]])
    dens = float(T.gmm_density_at(gmm3, q, humans)[0])
    assert dens > 0.05
    # under jit the engine runs its one dense kernel: one compilation for both lengths
    pdi_of = jax.jit(lambda s, e: hd.edge_costs(gmm3, s, e, jnp.asarray(humans))[1])
    for h in (1e-3, 1e-5):
        ends = q + np.array([[h, 0.0]])
        pdi = pdi_of(jnp.asarray(q), jnp.asarray(ends))
        assert float(pdi[0]) / h == pytest.approx(dens, rel=10 * h)


def _random_edges(rng, n, t_hi=6.0):
    a = np.c_[rng.uniform(-5, 5, (n, 2)), rng.uniform(-1, t_hi, n)]
    dt = rng.uniform(0, 2.5, n)
    d = rng.uniform(-1, 1, (n, 2))
    d *= np.minimum(1, 2 * dt / np.maximum(np.linalg.norm(d, axis=1), 1e-9))[:, None]
    b = np.c_[a[:, :2] + d, a[:, 2] + dt]
    b[: n // 10, :2] = a[: n // 10, :2]  # a tenth of them waiting edges
    return a, b


@pytest.mark.parametrize("n_edges", [60, 1500])  # the direct kernel and the two passes
def test_gated_equals_dense(timed, rng, n_edges):
    a, b = _random_edges(rng, n_edges)
    humans = np.c_[rng.uniform(-4, 4, (6, 2)), rng.uniform(-np.pi, np.pi, 6)]
    cost = TimedEdgeCost(timed, warm=False)  # compile only what the case runs
    got = cost(a, b, humans, 0.3)
    dense = np.asarray(timed_edge_pdi_dense(timed, a, b, humans, 0.3))
    gated = np.asarray(timed_edge_pdi_dense(timed, a, b, humans, 0.3, gate=True))
    assert np.mean(dense > 1e-3) > 0.05  # the case has danger to lose
    np.testing.assert_allclose(got, dense, atol=1e-6, rtol=0)
    np.testing.assert_allclose(got, gated, atol=1e-12, rtol=1e-12)
    # and the gate skips pairs: fewer evaluated than all
    skipped = gated == 0
    assert np.any(skipped & (dense > 0))


def test_direct_only_equals_the_two_passes_and_warms_one_kernel_per_bucket(timed, rng):
    """``direct_only``: a call of any size runs the direct kernel in pieces of
    ``DIRECT_EDGES``, with the two passes' values (the gated dense reference at 1e-12, as
    above); its warm-up of a further human bucket compiles that bucket's direct kernel and
    people table only (the full warm-up compiles 13 kernels a bucket), and nothing compiles in
    the calls after it. ``n_max = 23`` is no other test's, so the kernels start cold."""
    from hrdanger.compiles import count_compilations
    from hrdanger.costs.timed import DIRECT_EDGES

    a, b = _random_edges(rng, 3 * DIRECT_EDGES + 7)  # three full pieces and a partial one
    humans = np.c_[rng.uniform(-4, 4, (6, 2)), rng.uniform(-np.pi, np.pi, 6)]
    cost = TimedEdgeCost(timed, n_max=23, direct_only=True)
    cost.warm_up(humans.shape[0])  # the 16-person bucket, and the helpers every bucket shares
    with count_compilations() as warm:
        cost.warm_up(20)  # the 32-person bucket
    assert 1 <= warm() <= 2
    with count_compilations() as calls:
        got = cost(a, b, humans, 0.3)
        few = cost(a[:5], b[:5], humans, 0.3)
    assert calls() == 0
    gated = np.asarray(timed_edge_pdi_dense(timed, a, b, humans, 0.3, n_max=23, gate=True))
    two_pass = TimedEdgeCost(timed, n_max=23, warm=False)(a, b, humans, 0.3)
    assert np.mean(gated > 1e-3) > 0.05
    np.testing.assert_allclose(got, gated, atol=1e-12, rtol=1e-12)
    np.testing.assert_allclose(got, two_pass, atol=1e-12, rtol=1e-12)
    np.testing.assert_array_equal(few, got[:5])  # a piece's values do not depend on the call


def test_timed_edge_cost_one_person_is_its_path_index(timed, rng):
    """One person: the world-frame edge cost is the human-frame path index of the edge."""
    a, b = _random_edges(rng, 40, t_hi=3.0)
    pose = np.array([0.5, -0.3, 0.7])
    got = TimedEdgeCost(timed, horizon=1e9, warm=False)(a, b, pose[None], 0.0)
    qa = np.asarray(hd.to_human_frame(jnp.asarray(a[:, :2]), jnp.asarray(pose)))
    qb = np.asarray(hd.to_human_frame(jnp.asarray(b[:, :2]), jnp.asarray(pose)))
    expect = np.asarray(T.timed_path_danger_index(timed, qa, qb, a[:, 2], b[:, 2]))
    assert np.max(expect) > 0.5
    np.testing.assert_allclose(got, expect, atol=1e-6, rtol=0)


def test_timed_box_holds_the_n_sigma_boxes(timed, paper_timed):
    """Every tau in the span: the n-sigma box around the mean, widened by eps, is inside."""
    for model in (timed, paper_timed):
        for lo, hi in ((0.0, 0.05), (0.0, 4.0), (1.0, 1.3), (2.5, 4.0)):
            ln_lo, ln_hi, half = (float(x) for x in T.timed_box(model, lo, hi, EPS, 6.0))
            tau = np.linspace(lo, hi, 401)
            mean, var_ln, var_lt = _moments(model, tau)
            sd_lt = np.sqrt(var_lt)
            assert np.all(mean - 6 * np.sqrt(var_ln) - EPS >= ln_lo - 1e-12)
            assert np.all(mean + 6 * np.sqrt(var_ln) + EPS <= ln_hi + 1e-12)
            assert np.all(6 * sd_lt + EPS <= half + 1e-12)


def test_bad_input_names_it(timed):
    with pytest.raises(ValueError, match="tau"):
        T.timed_danger_index(timed, jnp.zeros(2), jnp.nan)
    with pytest.raises(TypeError, match="TimedStochasticModel"):
        T.timed_danger_index(hd.StochasticModel(), jnp.zeros(2), 1.0)
    with pytest.raises(ValueError, match="v_ref"):
        T.timed_path_danger_index(timed, jnp.zeros(2), jnp.ones(2), 0.0, 1.0, v_ref=0.0)
    cost = TimedEdgeCost(timed, warm=False)
    with pytest.raises(ValueError, match="forward in time"):
        cost(np.array([[0, 0, 1.0]]), np.array([[0, 0, 0.5]]), np.zeros((1, 3)), 0.0)
    with pytest.raises(ValueError, match="starts"):
        cost(np.array([[0, np.nan, 1.0]]), np.array([[0, 0, 1.5]]), np.zeros((1, 3)), 0.0)
