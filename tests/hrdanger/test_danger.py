"""DI and PDI against SciPy (method §13 accuracy targets) and their mathematical properties."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, stats

import hrdanger as hd
from hrdanger import reference as ref
from hrdanger.special import centred_interval

SM = hd.StochasticModel()


def gmm_variants(gmm):
    """The mixture with each of its danger indices (``hd.GMM_PDI``), the default first."""
    return tuple(dataclasses.replace(gmm, pdi=p) for p in hd.GMM_PDI)


def test_di_sm_float64_vs_scipy(rng):
    q = np.stack([rng.uniform(-1, 6, 2000), rng.uniform(-3, 3, 2000)], -1)
    got = hd.danger_index(SM, jnp.asarray(q))
    np.testing.assert_allclose(got, ref.di_sm(q[:, 0], q[:, 1]), atol=1e-12, rtol=0)
    # and against scipy.stats directly
    sd = np.sqrt(ref.sm_variance(q[:, 0]))
    direct = stats.norm.cdf(q[:, 1] + 0.25, scale=sd) - stats.norm.cdf(q[:, 1] - 0.25, scale=sd)
    np.testing.assert_allclose(got, np.where(q[:, 0] >= 0, direct, 0), atol=1e-12, rtol=0)


def test_di_sm_float32_vs_scipy(rng):
    q = np.stack([rng.uniform(-1, 6, 2000), rng.uniform(-3, 3, 2000)], -1)
    got = hd.danger_index(SM, jnp.asarray(q, jnp.float32))
    assert got.dtype == jnp.float32
    np.testing.assert_allclose(got, ref.di_sm(q[:, 0], q[:, 1]), atol=1e-6, rtol=0)


def test_centred_interval_float32_keeps_relative_precision(rng):
    """The float32 SM interval mass (two ``erfcc`` sharing one division) against SciPy's
    survival functions in float64 at the same float32 inputs, to the end of float32's normal
    range (about 13 sigma). Each ``erfc`` carries the fit's 1.2e-7 and the float32 rounding of
    its argument ``z``, which a Gaussian tail turns into a relative error of about ``2 z^2``
    ulp: the bound allows 8 ulp of each."""
    q = rng.uniform(-3, 3, 5_000).astype(np.float32)
    var = (10.0 ** rng.uniform(-4, 0.5, 5_000)).astype(np.float32)
    got = np.asarray(jax.jit(centred_interval)(q, np.float32(0.25), var))
    assert got.dtype == np.float32
    sd = np.sqrt(var.astype(np.float64))
    z_a = (np.abs(q.astype(np.float64)) - 0.25) / sd
    z_b = (np.abs(q.astype(np.float64)) + 0.25) / sd
    # inside the band 1 - sf(|z_a|) - sf(z_b), outside sf(z_a) - sf(z_b): no cancellation
    expect = np.where(
        z_a < 0,
        1.0 - stats.norm.sf(-z_a) - stats.norm.sf(z_b),
        stats.norm.sf(z_a) - stats.norm.sf(z_b),
    )
    ulp = 8 * 2.0**-24
    tails = stats.norm.sf(np.abs(z_a)) * (1 + 2 * z_a**2) + stats.norm.sf(z_b) * (1 + 2 * z_b**2)
    # and the rounding of the result itself (inside the band, near 1)
    bound = ulp * tails + 4 * 2.0**-24 * expect
    normal = expect > 1e-37  # float32's normal range
    assert np.sum(normal & (z_a > 8)) > 100  # the test reaches into the tail
    assert np.all(np.abs(got - expect)[normal] <= bound[normal])


def test_di_keeps_precision_in_the_tails():
    # 8-12 standard deviations out: erf(b) - erf(a) would return 0 (or noise) here.
    q = jnp.array([[4.0, 9.0], [4.0, 11.0], [3.0, -7.0]])
    got = np.asarray(hd.danger_index(SM, q))
    sd = np.sqrt(ref.sm_variance(np.asarray(q[:, 0])))
    lo, hi = np.abs(q[:, 1]) - 0.25, np.abs(q[:, 1]) + 0.25
    expect = stats.norm.sf(lo / sd) - stats.norm.sf(hi / sd)
    assert np.all(expect > 0) and np.all(expect < 1e-15)
    np.testing.assert_allclose(got, expect, rtol=1e-10)


def test_di_gmr_vs_scipy(gmm3, rng):
    q = np.stack([rng.uniform(-1, 5, 500), rng.uniform(-2, 2, 500)], -1)
    w, m, c = (np.asarray(x) for x in (gmm3.weights, gmm3.means, gmm3.covs))
    expect = ref.di_gmr(w, m, c, q[:, 0], q[:, 1])
    np.testing.assert_allclose(hd.danger_index(hd.GMR(gmm3), q), expect, atol=1e-12, rtol=0)
    got32 = hd.danger_index(hd.GMR(gmm3), jnp.asarray(q, jnp.float32))
    np.testing.assert_allclose(got32, expect, atol=1e-6, rtol=0)


def _dblquad_box(w, m, c, q, eps):
    total = 0.0
    for wk, mk, ck in zip(w, m, c):
        dist = stats.multivariate_normal(mk, ck)
        val, _ = integrate.dblquad(
            lambda y, x, d=dist: d.pdf([x, y]),
            q[0] - eps,
            q[0] + eps,
            q[1] - eps,
            q[1] + eps,
            epsabs=0,
            epsrel=1e-12,
        )
        total += wk * val
    return total


@pytest.mark.parametrize("eps", [0.05, 0.25, 0.3])
@pytest.mark.parametrize("sigma", [0.05, 0.2])
def test_di_gmm_box_vs_dblquad(eps, sigma):
    rho = 0.6
    cov = sigma**2 * np.array([[1.0, rho], [rho, 1.0]])
    w = np.array([0.7, 0.3])
    m = np.array([[1.0, 0.1], [1.2, -0.05]])
    c = np.stack([cov, np.diag([2 * sigma**2, sigma**2])])
    for pdi in ("box", "line"):  # eq. DI_GMM, the DI of both
        gmm = hd.GMM(jnp.asarray(w), jnp.asarray(m), jnp.asarray(c), pdi=pdi)
        for q in ([1.0, 0.1], [1.1, 0.0], [1.0 + 2 * sigma, 0.1 - sigma]):
            expect = _dblquad_box(w, m, c, q, eps)
            got = float(hd.danger_index(gmm, jnp.asarray(q), eps=eps))
            assert got == pytest.approx(expect, rel=1e-10)


def _band_mass(w, m, c, q_ln, eps):
    """``int_{q_ln-eps}^{q_ln+eps} f_GMM(p_ln) dp_ln`` from the exact marginal CDFs (the upper
    tail by survival functions, so a far band keeps its precision)."""
    sd = np.sqrt(c[:, 0, 0])
    mass = np.where(
        q_ln >= m[:, 0],
        stats.norm.sf(q_ln - eps, m[:, 0], sd) - stats.norm.sf(q_ln + eps, m[:, 0], sd),
        stats.norm.cdf(q_ln + eps, m[:, 0], sd) - stats.norm.cdf(q_ln - eps, m[:, 0], sd),
    )
    return float(np.sum(w * mass))


@pytest.mark.parametrize("eps", [0.05, 0.25, 0.3])
@pytest.mark.parametrize("sigma", [0.05, 0.2])
def test_di_gmm_conditional_vs_dblquad(eps, sigma):
    """The default GMM index: box mass (dblquad) over band mass (exact CDFs), 1e-10 relative."""
    rho = 0.6
    cov = sigma**2 * np.array([[1.0, rho], [rho, 1.0]])
    w = np.array([0.7, 0.3])
    m = np.array([[1.0, 0.1], [1.2, -0.05]])
    c = np.stack([cov, np.diag([2 * sigma**2, sigma**2])])
    gmm = hd.GMM(jnp.asarray(w), jnp.asarray(m), jnp.asarray(c))
    assert gmm.pdi == "conditional"
    for q in ([1.0, 0.1], [1.1, 0.0], [1.0 + 2 * sigma, 0.1 - sigma], [1.0 + 3 * sigma, 0.12]):
        expect = _dblquad_box(w, m, c, q, eps) / _band_mass(w, m, c, q[0], eps)
        got = float(hd.danger_index(gmm, jnp.asarray(q), eps=eps))
        assert got == pytest.approx(expect, rel=1e-10)


def test_di_gmm_conditional_far_from_every_component(gmm3):
    """Far ahead, where the band mass is 1e-39, the quotient keeps its precision (dblquad
    oracle at the conditional lateral mean, 1e-8 relative); where it underflows even in float64,
    the index stays finite, in [0, 1], with a finite gradient (no 0/0)."""
    w, m, c = (np.asarray(x) for x in (gmm3.weights, gmm3.means, gmm3.covs))
    q_ln = 12.0
    band = _band_mass(w, m, c, q_ln, 0.25)
    assert 1e-60 < band < 1e-30
    k = 1  # the widest marginal (variance 0.5) dominates far ahead
    q_lt = m[k, 1] + c[k, 0, 1] / c[k, 0, 0] * (q_ln - 0.25 - m[k, 0])
    expect = _dblquad_box(w, m, c, [q_ln, q_lt], 0.25) / band
    got = float(hd.danger_index(gmm3, jnp.array([q_ln, q_lt])))
    assert got == pytest.approx(expect, rel=1e-8)
    assert got > 0.1
    q = jnp.array([60.0, 0.0])
    assert _band_mass(w, m, c, 60.0, 0.25) == 0.0
    got = float(hd.danger_index(gmm3, q))
    assert np.isfinite(got) and 0.0 <= got <= 1.0
    assert np.all(np.isfinite(jax.grad(lambda x: hd.danger_index(gmm3, x))(q)))


def test_di_gmm_conditional_is_at_least_the_box_mass(gmm3, rng):
    """The band mass is at most 1, so the conditional index is never below the box mass; and
    its PDI is the box PDI's scale times the inverse band mass, at least as large."""
    q = np.stack([rng.uniform(-1, 5, 300), rng.uniform(-2, 2, 300)], -1)
    cond, box, _ = (np.asarray(hd.danger_index(g, q)) for g in gmm_variants(gmm3))
    assert np.all(cond >= box * (1 - 1e-12))
    a, b = q[:150], q[150:]
    pc, pb, _ = (np.asarray(hd.path_danger_index(g, a, b)) for g in gmm_variants(gmm3))
    assert np.all(pc >= pb * (1 - 1e-12))


@pytest.mark.parametrize("pdi", ["conditional", "box"])
def test_pdi_gmm_sums_match_quadrature_at_every_point(gmm3, rng, pdi):
    """The GMM sums of the SM/GMR form (eq. PDI_lin_sto_model's points, the GMM's DI at each)
    against the dblquad box and exact band masses, 1e-10 relative (float64)."""
    gmm = dataclasses.replace(gmm3, pdi=pdi)
    w, m, c = (np.asarray(x) for x in (gmm.weights, gmm.means, gmm.covs))
    for a, b in (([0.5, -0.2], [1.1, 0.3]), ([2.0, 0.5], [2.6, 0.1])):
        a, b = np.asarray(a), np.asarray(b)
        n = int(1 + np.ceil(np.linalg.norm(b - a) / 0.1))
        pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
        di = [_dblquad_box(w, m, c, p, 0.25) for p in pts]
        if pdi == "conditional":
            di = [d / _band_mass(w, m, c, p[0], 0.25) for d, p in zip(di, pts)]
        got = float(hd.path_danger_index(gmm, jnp.asarray(a), jnp.asarray(b)))
        assert got == pytest.approx(sum(di), rel=1e-10)


def test_pdi_gmm_closed_form_vs_quad(gmm3, rng):
    gmm_line = dataclasses.replace(gmm3, pdi="line")
    w, m, c = (np.asarray(x) for x in (gmm3.weights, gmm3.means, gmm3.covs))
    checked = 0
    for _ in range(12):
        a = rng.uniform([-1, -2], [5, 2])
        b = rng.uniform([-1, -2], [5, 2])
        d = b - a
        val, _ = integrate.quad(
            lambda s, a=a, d=d: ref.gmm_pdf(w, m, c, a + s * d),
            0,
            1,
            epsabs=0,
            epsrel=1e-13,
            limit=200,
        )
        expect = val * np.linalg.norm(d)
        got = float(hd.path_danger_index(gmm_line, jnp.asarray(a), jnp.asarray(b)))
        if expect > 1e-12:
            assert got == pytest.approx(expect, rel=1e-10)
            checked += 1
        else:
            assert 0.0 <= got <= 1e-12
    assert checked >= 6  # most random segments cross the mixture's mass


def test_pdi_sm_is_sum_over_uniform_points(rng):
    for _ in range(10):
        a, b = rng.uniform([-0.5, -1], [4, 1], size=(2, 2))
        n = int(1 + np.ceil(np.linalg.norm(b - a) / 0.1))
        t = np.linspace(0, 1, n)
        pts = a + t[:, None] * (b - a)
        expect = ref.di_sm(pts[:, 0], pts[:, 1]).sum()
        got = float(hd.path_danger_index(SM, jnp.asarray(a), jnp.asarray(b)))
        assert got == pytest.approx(expect, abs=1e-12)


def test_pdi_sm_numpy_baseline_and_the_sample_loop_bound(rng):
    """The benchmark's NumPy baseline equals the engine (float64), and the engine's result does
    not depend on the static cap ``n_max`` once it covers every segment (the sample loop stops
    at the batch's largest N)."""
    a = rng.uniform([-1, -3], [6, 3], (500, 2))
    ang = rng.uniform(-np.pi, np.pi, 500)
    b = a + rng.uniform(0.0, 1.5, (500, 1)) * np.stack([np.cos(ang), np.sin(ang)], -1)
    b[:5] = a[:5]  # zero-length segments: one point
    got = np.asarray(hd.path_danger_index(SM, a, b))
    np.testing.assert_allclose(ref.path_danger_index_sm(a, b), got, rtol=1e-12, atol=1e-14)
    for cap in (16, 17, 24, 200):  # 1.5 m at 0.1 m: at most 16 points
        np.testing.assert_array_equal(hd.path_danger_index(SM, a, b, n_max=cap), got)
    # past the cap a segment is sampled more coarsely, as the reference does
    np.testing.assert_allclose(
        hd.path_danger_index(SM, a, b, n_max=6),
        ref.path_danger_index_sm(a, b, n_max=6),
        rtol=1e-12,
        atol=1e-14,
    )
    f = np.float32
    p32 = ref.path_danger_index_sm(a.astype(f), b.astype(f))
    assert p32.dtype == np.float32
    np.testing.assert_allclose(p32, got, atol=2e-5)


def test_pdi_leading_batch_dims(gmm3, rng):
    a = rng.uniform(0, 3, (4, 5, 2))
    b = rng.uniform(0, 3, (4, 5, 2))
    for model in (SM, hd.GMR(gmm3), *gmm_variants(gmm3)):
        out = hd.path_danger_index(model, a, b)
        assert out.shape == (4, 5)
        flat = jax.vmap(lambda x, y, mm=model: hd.path_danger_index(mm, x, y))(
            a.reshape(-1, 2), b.reshape(-1, 2)
        )
        np.testing.assert_allclose(out.reshape(-1), flat, rtol=1e-12)


def _same_but_float32_ulps(dtype):
    """The odd-batch tests' comparison: bit for bit in float64, 1e-4 relative in float32 (the
    reason is in the first of them)."""
    if dtype == np.float64:
        return np.testing.assert_array_equal
    return functools.partial(np.testing.assert_allclose, rtol=1e-4, atol=0)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_an_odd_batch_gives_the_numbers_of_an_even_one(gmm3, rng, dtype):
    """An odd batch is padded by one copied segment (``numerics.even_batch``: on the CPU, XLA
    runs a loop over an odd length that holds an ``rsqrt`` as scalar code, 9x slower): its
    values are those of any batch holding the same segments, under ``jit``, ``vmap`` and
    ``grad``, for 1-D and 2-D batches, and a per-segment ``eps`` is evaluated unpadded.

    In float64 bit for bit. In float32 each shape is its own compiled loop, and with 512-bit
    vectors (``hd.use_wide_vectors``) XLA's vector ``rsqrt`` and its scalar one (a batch's
    last items past the vectors) differ by an ulp, which a tail ``erfc(z)`` multiplies by
    about ``2 z^2``: measured up to 128 ulps (1.5e-5) relative on 2.8e-11, and float32
    gradients differ by up to 74 ulps with either width; so 1e-4 relative there, against the
    O(1) errors of a misplaced or missing item."""
    a = rng.uniform([-1, -2], [5, 2], (16, 2)).astype(dtype)
    b = (a + rng.uniform(-1.5, 1.5, (16, 2))).astype(dtype)
    close = _same_but_float32_ulps(dtype)
    pdi = jax.jit(lambda a, b: hd.path_danger_index(SM, a, b))
    even = np.asarray(pdi(a, b))
    for n in (15, 9, 1):
        close(np.asarray(pdi(a[:n], b[:n])), even[:n])
    grid = np.asarray(pdi(a[:15].reshape(3, 5, 2), b[:15].reshape(3, 5, 2)))
    close(grid, even[:15].reshape(3, 5))
    mapped = jax.vmap(pdi)(a[:15].reshape(5, 3, 2), b[:15].reshape(5, 3, 2))
    close(np.asarray(mapped).reshape(-1), even[:15])
    total = lambda b, n: jnp.sum(hd.path_danger_index(SM, a[:n], b))  # noqa: E731
    grad_even = np.asarray(jax.grad(total)(b, 16))
    close(np.asarray(jax.grad(total)(b[:15], 15)), grad_even[:15])
    per_item = hd.path_danger_index(SM, a[:15], b[:15], eps=np.full(15, 0.25, dtype))
    close(np.asarray(per_item), even[:15])
    if dtype != np.float64:  # (the mixture fixture is float64)
        return
    for model in (hd.GMR(gmm3), *gmm_variants(gmm3)):  # exp and log: to 8 ulps
        even = np.asarray(hd.path_danger_index(model, a, b))
        odd = np.asarray(hd.path_danger_index(model, a[:15], b[:15]))
        np.testing.assert_allclose(odd, even[:15], rtol=8 * np.finfo(dtype).eps, atol=0)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_point_danger_of_an_odd_batch_is_that_of_an_even_one(gmm3, rng, dtype):
    """The point index of an odd batch runs padded as two even rows (``even_batch`` with
    ``elementwise``: its loop would otherwise fuse with the cut into an odd-length one): the
    values and gradients of any batch holding the same points, for 1-D and 2-D batches: the
    SM's values bit for bit in float64, the rest to rounding (float32 as in the path index's
    test above)."""
    q = rng.uniform([-1, -2], [5, 2], (16, 2)).astype(dtype)
    close = _same_but_float32_ulps(dtype)
    ulps = functools.partial(np.testing.assert_allclose, rtol=8 * np.finfo(dtype).eps, atol=0)
    models = (SM, hd.GMR(gmm3), *gmm_variants(gmm3)) if dtype == np.float64 else (SM,)
    for model in models:
        same = close if model is SM else ulps  # the mixtures' exp and log: to a few ulps
        di = jax.jit(lambda q, mm=model: hd.danger_index(mm, q))
        even = np.asarray(di(q))
        for n in (15, 13, 9, 3):
            same(np.asarray(di(q[:n])), even[:n])
        same(np.asarray(di(q[:15].reshape(5, 3, 2))), even[:15].reshape(5, 3))
    # the gradient's backward loop is fused otherwise in the two-row map: ~10 ulps in float64
    total = lambda q: jnp.sum(hd.danger_index(SM, q))  # noqa: E731
    np.testing.assert_allclose(
        jax.grad(total)(q[:15]),
        np.asarray(jax.grad(total)(q))[:15],
        rtol=1e-13 if dtype == np.float64 else 1e-4,
    )


def test_gradients_finite_at_zero_length_and_zero_weight(gmm3):
    """A zero-length segment has one sample, at ``a`` (and the line integral is 0 there with
    a zero gradient), so ``dPDI/db = 0`` exactly; the DI's gradient there is the central
    difference's. The box and line indices are linear in the weights, so ``dPDI/dw_k`` is the
    PDI of component ``k`` alone, a zero weight included; the conditional index and GMR take
    the weights through ``safe_log``, whose gradient at ``w = 0`` is 0 by convention (a
    dropped component stays dropped), and the positive weight's is the central difference's."""
    gz = hd.GMM(jnp.array([0.0, 1.0, 0.0]), gmm3.means, gmm3.covs)
    a = jnp.array([1.0, 0.2])
    h = 1e-6

    def central(f, x, i):
        return (f(x.at[i].add(h)) - f(x.at[i].add(-h))) / (2 * h)

    for model in (SM, hd.GMR(gmm3), hd.GMR(gz), *gmm_variants(gmm3), *gmm_variants(gz)):
        g = jax.grad(lambda b, mm=model: hd.path_danger_index(mm, a, b))(a)
        np.testing.assert_array_equal(g, 0.0)
        di = lambda q, mm=model: hd.danger_index(mm, q)  # noqa: E731
        gw = jax.grad(di)(a)
        np.testing.assert_allclose(gw, [central(di, a, i) for i in range(2)], rtol=1e-6)
    for pdi in hd.GMM_PDI:
        f = lambda w, p=pdi: hd.path_danger_index(hd.GMM(w, gz.means, gz.covs, p), a, a + 1.0)  # noqa: E731
        gp = np.asarray(jax.grad(f)(gz.weights))
        if pdi == "conditional":
            assert gp[0] == gp[2] == 0.0
            # the weights are normalised: along w_1 alone the index does not change
            assert abs(gp[1]) < 1e-12 and abs(central(f, gz.weights, 1)) < 1e-9
        else:
            alone = [f(jnp.eye(3)[k]) for k in range(3)]
            np.testing.assert_allclose(gp, alone, rtol=1e-12)
            assert gp[0] > 0 and gp[2] > 0  # the zero weights' components are near a
    fr = lambda w: hd.danger_index(hd.GMR(hd.GMM(w, gz.means, gz.covs)), a)  # noqa: E731
    gr = np.asarray(jax.grad(fr)(gz.weights))
    assert gr[0] == gr[2] == 0.0 and abs(gr[1]) < 1e-12 and abs(central(fr, gz.weights, 1)) < 1e-9


def test_gradient_matches_finite_differences(gmm3):
    a = jnp.array([0.4, -0.3])
    b0 = jnp.array([2.5, 0.4])
    for model in (SM, hd.GMR(gmm3), *gmm_variants(gmm3)):
        f = lambda b, mm=model: hd.path_danger_index(mm, a, b, ds=0.1)  # noqa: E731
        g = jax.grad(f)(b0)
        h = 1e-6
        # N stays constant for these small moves, so the sum is smooth in b
        fd = [(f(b0.at[i].add(h)) - f(b0.at[i].add(-h))) / (2 * h) for i in range(2)]
        np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-8)


@pytest.fixture(scope="module")
def gmm2():
    """A two-component mixture, built in the module's float64 (a fixture, not a constant)."""
    return hd.GMM(
        jnp.array([0.6, 0.4]),
        jnp.array([[1.0, 0.0], [3.0, 0.5]]),
        jnp.array([[[0.3, 0.05], [0.05, 0.08]], [[0.6, -0.1], [-0.1, 0.2]]]),
    )


@settings(max_examples=60, deadline=None)
@given(
    q_ln=st.floats(-5, 10),
    q_lt=st.floats(-5, 5),
    eps=st.floats(0.01, 1.0),
    s2=st.floats(0.01, 3.0),
)
def test_di_is_a_probability(gmm2, q_ln, q_lt, eps, s2):
    model = hd.StochasticModel(sigma2_lt=s2)
    q = jnp.array([q_ln, q_lt])
    for m in (model, hd.GMR(gmm2), *gmm_variants(gmm2)):
        di = float(hd.danger_index(m, q, eps=eps))
        assert 0.0 <= di <= 1.0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-6, 6), min_size=4, max_size=4))
def test_pdi_is_non_negative(gmm2, xs):
    a, b = jnp.array(xs[:2]), jnp.array(xs[2:])
    for m in (SM, hd.GMR(gmm2), *gmm_variants(gmm2)):
        assert float(hd.path_danger_index(m, a, b)) >= 0.0


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: hd.danger_index(SM, jnp.array([jnp.nan, 0.0])), "q must be finite"),
        (lambda: hd.danger_index(SM, jnp.zeros(2), eps=-0.1), "eps must be > 0"),
        (lambda: hd.danger_index(SM, jnp.zeros(3)), r"q must have shape \(\.\.\., 2\)"),
        (lambda: hd.path_danger_index(SM, jnp.zeros(2), jnp.ones(2), ds=0.0), "ds must be > 0"),
        (lambda: hd.path_danger_index(SM, jnp.zeros(2), jnp.array([1, jnp.inf])), "b must be"),
    ],
)
def test_bad_input_is_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_unknown_model_type():
    with pytest.raises(TypeError, match="model must be"):
        hd.danger_index(object(), jnp.zeros(2))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_union_over_humans_one_by_one_equals_the_union_on_an_axis(rng, gmm3, dtype):
    # pdi_union_rows takes each human's frame as its own arrays; pdi_points_sum combines a
    # trailing human axis: the same union terms in the same order, equal to the last bits
    # XLA's code for the two layouts rounds differently (its fused multiply-adds)
    from hrdanger.danger import pdi_points_sum, pdi_union_rows

    e, h = 400, 5
    a = rng.uniform([-1, -2], [5, 2], (e, h, 2)).astype(dtype)
    b = (a + rng.normal(scale=1.5, size=(e, h, 2))).astype(dtype)  # up to ~60 samples
    for model in (SM, hd.GMR(gmm3)):
        model = jax.tree.map(lambda x: jnp.asarray(x, dtype), model)  # the inputs' dtype
        a_j, b_j = jnp.asarray(a), jnp.asarray(b)
        axis = pdi_points_sum(
            model, a_j[..., 0], a_j[..., 1], b_j[..., 0], b_j[..., 1], 0.25, 0.1, 64, 1
        )
        rows = [(a_j[:, k, 0], a_j[:, k, 1], b_j[:, k, 0], b_j[:, k, 1]) for k in range(h)]
        one_by_one = pdi_union_rows(model, rows, 0.25, 0.1, 64)
        assert one_by_one.dtype == dtype and np.all(np.asarray(axis) > 0)
        rtol = 1e-6 if dtype == np.float32 else 1e-14
        np.testing.assert_allclose(np.asarray(one_by_one), np.asarray(axis), rtol=rtol)
