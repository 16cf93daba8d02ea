"""Future regions against SciPy's ConvexHull and the segment gate against brute force."""

import jax.numpy as jnp
import numpy as np
import pytest
from matplotlib.path import Path

import hrdanger as hd
from hrdanger import reference as ref


def _unique_ccw(poly):
    poly = np.asarray(poly)
    keep = np.r_[True, np.any(np.abs(np.diff(poly, axis=0)) > 1e-12, axis=1)]
    out = poly[keep]
    if np.allclose(out[0], out[-1]):
        out = out[:-1]
    return out


def _area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@pytest.mark.parametrize("params", [dict(), dict(sigma2_v0=0.05), dict(sigma2_lt=1.2, v_ln=1.4)])
def test_sm_region_is_the_convex_hull(params):
    model = hd.StochasticModel(**params)
    poly = np.asarray(hd.region_polygon(model, 4.0))
    hull = ref.sm_region(horizon=4.0, **params)
    assert _area(poly) == pytest.approx(_area(hull), rel=1e-9)  # CCW: positive area
    got = _unique_ccw(poly)
    # every hull vertex is a vertex of the polygon and vice versa (collinear repeats aside)
    for v in hull:
        assert np.min(np.linalg.norm(got - v, axis=1)) < 1e-9
    # ... and every polygon vertex lies on or inside the hull (matplotlib's radius sign
    # convention depends on the orientation: test with both)
    closed = Path(np.vstack([hull, hull[:1]]))
    inside = closed.contains_points(got, radius=1e-9) | closed.contains_points(got, radius=-1e-9)
    assert inside.all()


def test_gmr_region_contains_mean_path(gmm3):
    gmr = hd.GMR(gmm3)
    poly = np.asarray(hd.region_polygon(gmr, 4.0))
    assert _area(poly) > 0
    p = np.linspace(0.05, 4.75, 30)
    mean, _ = gmr.mean_var(jnp.asarray(p))
    pts = np.stack([p, np.asarray(mean)], -1)
    assert Path(_unique_ccw(poly)).contains_points(pts, radius=1e-9).all()


def test_future_region_world_frame_matches_rotation():
    model = hd.StochasticModel()
    pose = jnp.array([2.0, -1.0, 0.7])
    world = np.asarray(hd.future_region(model, pose))
    local = np.asarray(hd.region_polygon(model, 4.0))
    back = np.asarray(hd.to_human_frame(jnp.asarray(world), pose))
    np.testing.assert_allclose(back, local, atol=1e-12)
    batched = hd.future_region(model, jnp.stack([pose, pose + 1.0]))
    assert batched.shape == (2, local.shape[0], 2)


def test_segment_gate_matches_separating_axis(rng):
    hull = ref.sm_region(horizon=4.0)
    poly = jnp.asarray(hd.region_polygon(hd.StochasticModel(), 4.0))
    a = rng.uniform([-2, -5], [7, 5], (4000, 2))
    b = a + rng.normal(scale=1.5, size=(4000, 2))
    got = np.asarray(hd.segment_hits_polygon(jnp.asarray(a), jnp.asarray(b), poly))
    expect = ref.segments_hit_convex(a, b, hull)
    assert 0.05 < expect.mean() < 0.95
    assert np.array_equal(got, expect)


def test_future_region_bad_input():
    with pytest.raises(ValueError, match="pose must be finite"):
        hd.future_region(hd.StochasticModel(), jnp.array([0.0, jnp.nan, 0.0]))
    with pytest.raises(ValueError, match="horizon must be > 0"):
        hd.future_region(hd.StochasticModel(), jnp.zeros(3), horizon=0.0)
    with pytest.raises(ValueError, match=r"pose must have shape"):
        hd.future_region(hd.StochasticModel(), jnp.zeros(2))


def test_default_gmr_region_covers_the_turning_classes():
    """method §5 choice changed (docs/engine.md): the total-variance region of the class-weighted
    GMR holds the mean paths of all three classes, where Calinon's summary misses the turns."""
    models = hd.load_models()
    gmr = models["gmr"]
    default = Path(np.asarray(hd.region_polygon(gmr, 4.0)))
    calinon = Path(np.asarray(hd.region_polygon(gmr, 4.0, variance="calinon")))
    p = jnp.linspace(0.2, 4.6, 12)
    for c in "SRL":
        mean, _ = models[f"gmr_{c}"].mean_var(p)
        pts = np.stack([np.asarray(p), np.asarray(mean)], -1)
        assert default.contains_points(pts).all(), c
    turning = [models[f"gmr_{c}"].mean_var(p)[0] for c in "RL"]
    missed = [
        ~calinon.contains_points(np.stack([np.asarray(p), np.asarray(m)], -1)) for m in turning
    ]
    assert np.mean(missed) > 0.3


def test_gmr_log_pdf_matches_pdf(gmm3):
    gmr = hd.GMR(gmm3)
    lt = jnp.linspace(-3, 3, 13)
    np.testing.assert_allclose(jnp.exp(gmr.log_pdf(lt, 1.7)), gmr.pdf(lt, 1.7), rtol=1e-12)
    mix = hd.combine_gmrs([gmr, hd.GMR(gmm3)], [1, 3])
    np.testing.assert_allclose(jnp.exp(mix.log_pdf(lt, 0.4)), mix.pdf(lt, 0.4), rtol=1e-12)
    assert np.isfinite(float(gmr.log_pdf(60.0, 1.0)))  # far tail: no log(0)
