"""Cost objects: the danger cost is the engine's PDI, gated soundly."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hrdanger as hd
from hrdanger import timed as hd_timed
from hrdanger.costs.timed import timed_edge_pdi_dense
from planner import DangerCost, LengthCost, RadialDangerCost
from planner.costs import gated_pdi
from planner.obstacles import point_segment_distance

HUMANS = np.array([[0.0, 0.0, 0.3], [2.0, 1.0, 2.0], [1.0, -3.0, -1.0]])


def _segments(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-4, 6, (n, 2))
    return a, a + np.clip(rng.normal(0, 0.6, (n, 2)), -2.0, 2.0)


def _outside_gates(cost, a, b):
    near = np.zeros(len(a), bool)
    for c, r in cost.gates():
        near |= point_segment_distance(c, a, b) <= r
    return ~near


@pytest.mark.parametrize("model", [hd.StochasticModel(), hd.StochasticModel(sigma2_v0=0.05)])
def test_danger_cost_is_the_engine_pdi_and_gates_are_sound(model):
    a, b = _segments()
    cost = DangerCost(model, warm=False)  # compile only what the test runs
    cost.set_humans(HUMANS)
    pdi = cost.pdi(a, b)
    # Independent of the cap while every segment's points fit (here L < 3.1 m, N <= 32).
    assert np.all(1 + np.ceil(np.linalg.norm(b - a, axis=1) / 0.1) <= 32)
    _, want = hd.edge_costs(model, a, b, HUMANS, n_max=32)
    np.testing.assert_allclose(pdi, np.asarray(want), rtol=1e-12, atol=0)
    assert np.count_nonzero(pdi) > 100
    assert np.all(pdi[_outside_gates(cost, a, b)] == 0.0)


def test_warm_false_runs_no_warm_up_and_gives_the_same_numbers(monkeypatch):
    # warm=False: a call compiles what it runs, nothing of hd.warm_up's (stubbed here, so
    # that nothing is compiled for the bucket); switched on later, the next call warms
    warmed = []
    monkeypatch.setattr(hd, "warm_up", lambda *a, **k: warmed.append(a[1]))
    a, b = _segments(50)
    cost = DangerCost(hd.StochasticModel(), warm=False)
    cost.set_humans(HUMANS)
    cold = cost.pdi(a, b)
    assert warmed == []
    cost.warm = True
    np.testing.assert_array_equal(cost.pdi(a, b), cold)
    assert warmed == [len(HUMANS)]
    timed = DangerCost(hd.load_models()["sm_timed"], timed=True, warm=False)
    assert not timed.timed_cost.warm  # the timed engine's own flag follows
    timed.warm = True
    assert timed.timed_cost.warm


def test_danger_cost_warms_each_configuration_once_and_follows_a_new_model(monkeypatch):
    # the cost remembers what it warmed (the engine's own lookup costs about 40 us a call) and
    # the model converted for the engine; a new model, horizon or human bucket warms again,
    # and a swapped-in model's PDIs are those of a cost built with it
    warmed = []
    real = hd.warm_up
    monkeypatch.setattr(hd, "warm_up", lambda *a, **k: warmed.append((a[1], k["horizon"])))
    a, b = _segments(50)
    cost = DangerCost(hd.StochasticModel(), warm=True)
    cost.set_humans(HUMANS)
    first = cost.pdi(a, b)
    np.testing.assert_array_equal(cost.pdi(a, b), first)
    assert warmed == [(3, cost.horizon)]
    cost.set_humans(np.tile(HUMANS, (6, 1)))  # 18 people: the bucket of 32
    cost.pdi(a, b)
    cost.set_humans(HUMANS)
    cost.pdi(a, b)
    assert warmed == [(3, cost.horizon), (18, cost.horizon)]
    cost.horizon = 3.0
    cost.pdi(a, b)
    assert warmed[-1] == (3, 3.0)
    other = hd.StochasticModel(sigma2_lt=0.2)
    cost.model = other
    got = cost.pdi(a, b)
    assert len(warmed) == 4
    monkeypatch.setattr(hd, "warm_up", real)
    fresh = DangerCost(other, horizon=3.0, warm=False)
    fresh.set_humans(HUMANS)
    np.testing.assert_array_equal(got, fresh.pdi(a, b))
    assert not np.array_equal(got, first)


def test_danger_cost_without_humans_is_zero():
    cost = DangerCost(hd.StochasticModel())
    a, b = _segments(10)
    assert np.all(cost.pdi(a, b) == 0.0)


def test_danger_cost_bad_arguments():
    with pytest.raises(ValueError, match="eps"):
        DangerCost(hd.StochasticModel(), eps=-0.1)
    with pytest.raises(ValueError, match="n_max"):
        DangerCost(hd.StochasticModel(), n_max=1)
    with pytest.raises(ValueError, match="combine"):
        DangerCost(hd.StochasticModel(), combine="max")
    with pytest.raises(ValueError, match="poses"):
        DangerCost(hd.StochasticModel()).set_humans(np.array([[0.0, np.nan, 0.0]]))


def test_radial_stand_in_by_hand_and_gated():
    cost = RadialDangerCost(weight=1.0, sigma=0.5, cutoff=1.0, ds=0.5)
    cost.set_humans(np.array([[0.0, 0.0, 0.0]]))
    # Points (0,0.5), (0.5,0.5), (1,0.5): N = 1 + ceil(1 / 0.5) = 3.
    got = cost.pdi(np.array([[0.0, 0.5]]), np.array([[1.0, 0.5]]))[0]
    want = sum(np.exp(-(x * x + 0.25) / (2 * 0.25)) for x in (0.0, 0.5, 1.0))
    assert got == pytest.approx(want, rel=1e-14)
    assert cost.pdi(np.array([[0.0, 1.1]]), np.array([[1.0, 1.1]]))[0] == 0.0
    a, b = _segments(500)
    assert np.all(cost.pdi(a, b)[_outside_gates(cost, a, b)] == 0.0)


def test_length_cost():
    a, b = _segments(7)
    assert np.all(LengthCost().pdi(a, b) == 0.0) and LengthCost().gates() == []


def test_danger_gates_hold_every_future_region():
    """The gate circles (the region's circle moved with each pose) contain every vertex of
    the engine's world-frame future region at that pose, float32 cost included."""
    rng = np.random.default_rng(3)
    poses = np.c_[rng.uniform(-20, 20, (9, 2)), rng.uniform(-np.pi, np.pi, 9)]
    for dtype in ("float32", None):
        cost = DangerCost(hd.StochasticModel(sigma2_v0=0.05), dtype=dtype)
        cost.set_humans(poses)
        regions = np.asarray(hd.future_region(cost.model, poses, horizon=cost.horizon))
        assert len(cost.gates()) == len(poses)
        for (c, r), poly in zip(cost.gates(), regions):
            far = np.linalg.norm(poly - c, axis=1).max()
            assert far < r <= far * (1 + 1e-4) + 1e-3  # holds the region, and not loosely


# --- method §5b: danger in time, and the space-time sampling of the untimed models ----------
def _spacetime_edges(n=2000, seed=1):
    """Feasible space-time edges (at most 2 m/s), a tenth of them waiting, over 6 s."""
    rng = np.random.default_rng(seed)
    a = np.c_[rng.uniform(-4, 6, (n, 2)), rng.uniform(0.0, 6.0, n)]
    dt = rng.uniform(0.0, 2.0, n)
    d = rng.normal(0, 0.8, (n, 2))
    d *= np.minimum(1.0, 2.0 * dt / np.maximum(np.linalg.norm(d, axis=1), 1e-12))[:, None]
    b = np.c_[a[:, :2] + d, a[:, 2] + dt]
    b[: n // 10, :2] = a[: n // 10, :2]
    return a, b


def test_timed_danger_cost_gating_drops_no_pair_that_matters():
    """The planner's circles pre-select, the engine's timed gate decides; together they equal
    every pair evaluated (the dense reference, float64) within 1e-6 on random edges."""
    model = hd.load_models()["sm_timed"]
    a, b = _spacetime_edges()
    with jax.enable_x64(True):
        cost = DangerCost(model, timed=True, dtype="float64", warm=False)  # only what it runs
        cost.set_humans(HUMANS, time=0.5)
        got = gated_pdi(cost, a[:, :2], b[:, :2], (a[:, 2], b[:, 2]))
        dense = np.asarray(timed_edge_pdi_dense(model, a, b, HUMANS, 0.5))
    assert np.mean(dense > 1e-3) > 0.05
    assert np.mean(got == 0) > 0.2  # and the gates skip work
    np.testing.assert_allclose(got, dense, atol=1e-6, rtol=0)


def test_timed_warm_up_leaves_no_human_bucket_to_compile():
    # warm_up(max_humans) before a run must cover a tick with fewer people than the most
    # (a smaller bucket): it warmed only the largest, so a plaza tick with 10 people
    # compiled the 16-person kernels mid-run (a 10 s tick). n_max = 27 is no other test's,
    # so these kernels start cold in this process
    from hrdanger.compiles import count_compilations

    cost = DangerCost(hd.load_models()["sm_timed"], timed=True, n_max=27)
    cost.warm_up(20)  # the buckets of 16 and 32 people
    a, b = _spacetime_edges()
    rng = np.random.default_rng(5)
    with count_compilations() as compiles:
        for h in (3, 20):
            humans = np.c_[rng.uniform(-2, 2, (h, 2)), rng.uniform(-np.pi, np.pi, h)]
            cost.set_humans(humans, time=0.5)
            for e in (5, a.shape[0]):  # the direct kernel and the gated chunks
                pdi = cost.pdi(a[:e], b[:e])
                assert np.all(np.isfinite(pdi))
    assert compiles() == 0


def test_spacetime_sampling_of_an_untimed_model():
    """A waiting edge counts N_st = 1 + ceil(v_ref dt / ds) samples of its point; an edge at
    the reference speed keeps the paper's PDI; ``sampling="spatial"`` ignores the times."""
    model = hd.StochasticModel()
    st = DangerCost(model, warm=False)  # compile only what the test runs
    paper = DangerCost(model, sampling="spatial", warm=False)
    assert st.uses_time and not paper.uses_time
    for c in (st, paper):
        c.set_humans(HUMANS[:1], time=0.0)
    q = np.array([[1.0, 0.4]])
    di = float(hd.danger_index(model, hd.to_human_frame(q[0], HUMANS[0])))
    wait = st.pdi(np.c_[q, [0.5]], np.c_[q, [1.5]])  # 1 s: 21 samples at 2 m/s, ds = 0.1 m
    assert float(wait[0]) == pytest.approx(21 * di, rel=1e-6)
    assert float(paper.pdi(q, q)[0]) == pytest.approx(di, rel=1e-6)
    a, b = np.array([[0.5, 0.2]]), np.array([[1.7, 0.6]])
    fast = np.hypot(*(b - a)[0]) / 2.0  # the duration of a move at exactly v_ref
    moving = st.pdi(np.c_[a, [0.0]], np.c_[b, [fast]])
    assert float(moving[0]) == pytest.approx(float(paper.pdi(a, b)[0]), rel=1e-6)


@pytest.mark.slow  # the GMM engine's kernels compile on the first call (about a minute)
def test_spacetime_sampling_of_the_gmm_waiting_edges():
    """The line-integral GMM's PDI: a moving edge scales by L_st / L, a waiting one gets the
    danger density at its point times L_st = v_ref dt (the limit of short edges). The default
    GMM sums its DI over points, as SM and GMR: a waiting edge gets N_st times its point's."""
    cond = hd.load_models()["gmm"]
    gmm = dataclasses.replace(cond, pdi="line")
    q3 = np.array([[1.0, 0.3, 0.0]])
    cost_c = DangerCost(cond, warm=False)  # compile only what the test runs
    cost_c.set_humans(HUMANS, time=0.0)
    spatial = DangerCost(cond, sampling="spatial", warm=False)
    spatial.set_humans(HUMANS, time=0.0)
    point = float(spatial.pdi(q3[:, :2], q3[:, :2])[0])
    assert point > 0.01
    wait_c = cost_c.pdi(q3, q3 + [[0.0, 0.0, 0.5]])
    assert float(wait_c[0]) == pytest.approx(11.0 * point, rel=1e-5)  # 1 + 2 m/s x 0.5 s / ds
    with pytest.raises(ValueError, match="model.pdi must be 'line'"):
        hd_timed.gmm_density_at(cond, q3[:, :2], HUMANS)
    cost = DangerCost(gmm, warm=False)
    cost.set_humans(HUMANS, time=0.0)
    q = np.array([[1.0, 0.3]])
    dens = float(hd_timed.gmm_density_at(gmm, q, HUMANS)[0])
    assert dens > 0.01
    wait = cost.pdi(np.c_[q, [0.0]], np.c_[q, [0.5]])
    assert float(wait[0]) == pytest.approx(2.0 * 0.5 * dens, rel=1e-5)
    a, b = np.array([[0.6, 0.1]]), np.array([[1.2, 0.4]])
    length = float(np.hypot(*(b - a)[0]))
    slow = cost.pdi(np.c_[a, [0.0]], np.c_[b, [length]])  # 1 m/s: L_st = 2 L
    # the paper's spatial PDI from the engine's dense kernel (one compilation under jit)
    spatial = jax.jit(lambda s, e: hd.edge_costs(gmm, s, e, jnp.asarray(HUMANS))[1])
    ref = float(spatial(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32))[0])
    assert float(slow[0]) == pytest.approx(2.0 * ref, rel=1e-5)


def test_timed_danger_cost_bad_arguments():
    with pytest.raises(ValueError, match="TimedStochasticModel"):
        DangerCost(hd.StochasticModel(), timed=True)
    with pytest.raises(ValueError, match="timed=True"):
        DangerCost(hd.load_models()["sm_timed"])
    with pytest.raises(ValueError, match="sampling"):
        DangerCost(hd.StochasticModel(), sampling="time")
    with pytest.raises(ValueError, match="small_calls"):
        DangerCost(hd.StochasticModel(), small_calls=True)
    cost = DangerCost(hd.load_models()["sm_timed"], timed=True)
    cost.set_humans(HUMANS)
    with pytest.raises(ValueError, match=r"\(E, 3\)"):
        cost.pdi(np.zeros((2, 2)), np.ones((2, 2)))
    with pytest.raises(ValueError, match="time"):
        cost.set_humans(HUMANS, time=float("nan"))
