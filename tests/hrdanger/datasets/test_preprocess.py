"""Preprocessing of method §9 and the prediction windows of method §6."""

from __future__ import annotations

import numpy as np
import pytest

from hrdanger.datasets import Track, load_biwi, resample_track
from hrdanger.datasets.preprocess import (
    CLASS_NAMES,
    class_observations,
    classify_paths,
    path_windows,
    prediction_windows,
    training_paths,
)


def _track(pid, t, x, y):
    return Track(ped_id=pid, frame=np.arange(len(t)) * 10, t=np.asarray(t), xy=np.c_[x, y])


def _arc_track(pid, curvature, heading, origin=(0.0, 0.0), speed=1.3, duration=6.0):
    """A walker on a circular arc (curvature > 0 turns left), annotated every 0.4 s."""
    t = np.arange(0, duration + 1e-9, 0.4)
    s = speed * t
    if curvature == 0:
        ln, lt = s, np.zeros_like(s)
    else:
        ln = np.sin(curvature * s) / curvature
        lt = (1 - np.cos(curvature * s)) / curvature
    c, si = np.cos(heading), np.sin(heading)
    x = origin[0] + c * ln - si * lt
    y = origin[1] + si * ln + c * lt
    return _track(pid, t, x, y)


def test_classify_paths_hand_worked():
    ends = np.array([0.49, -0.5, 0.5, -0.2, -3.0])
    paths = np.zeros((5, 3, 2))
    paths[:, -1, 1] = ends
    np.testing.assert_array_equal(classify_paths(paths), [0, 1, 2, 0, 1])
    assert CLASS_NAMES == ("S", "R", "L")
    with pytest.raises(ValueError, match="straight_tol=0"):
        classify_paths(paths, straight_tol=0)


def test_training_paths_classes_and_frame_invariance():
    tracks = [
        _arc_track(1, 0.0, 0.3),  # straight
        _arc_track(2, 0.12, -2.0, origin=(5, 1)),  # turns left
        _arc_track(3, -0.12, 1.0, origin=(-3, 4)),  # turns right
        _arc_track(4, 0.0, 0.0, duration=3.0),  # too short for a 4.8 s window
    ]
    tp = training_paths(tracks)
    assert tp.n_candidates == 3 and tp.n_backward == 0
    np.testing.assert_array_equal(tp.ped_id, [1, 2, 3])
    np.testing.assert_array_equal(tp.labels, [0, 2, 1])
    assert tp.counts() == {"S": 1, "R": 1, "L": 1}
    assert tp.paths.shape == (3, 49, 2)
    np.testing.assert_allclose(tp.paths[:, 0], 0.0, atol=1e-12)
    # The arc in its own frame, independent of where and which way it was walked: the analytic
    # arc (a straight line has p_lt = 0 exactly; the arcs lie on the circle of radius 1/0.12).
    np.testing.assert_allclose(tp.paths[0, :, 1], 0.0, atol=1e-9)
    np.testing.assert_allclose(tp.paths[0, :, 0], 1.3 * 0.1 * np.arange(49), atol=1e-9)
    # mirrored arcs, walked from other places in other directions, are mirrored paths: the
    # spline, the smoothing and the frame are linear in the coordinates and equivariant
    np.testing.assert_allclose(tp.paths[1], tp.paths[2] * [1, -1], atol=1e-9)
    # The chord from the start, |p(s)| = 2 sin(kappa s / 2) / kappa, does not depend on the
    # (smoothed) start heading: the spline reproduces the arc to a millimetre.
    s = 1.3 * 0.1 * np.arange(49)
    chord = 2 * np.sin(0.12 * s / 2) / 0.12
    np.testing.assert_allclose(np.hypot(*tp.paths[1].T), chord, atol=1e-3)
    np.testing.assert_allclose(np.hypot(*tp.paths[2].T), chord, atol=1e-3)


def test_backward_paths_removed_and_stride():
    t = np.arange(0, 6.01, 0.4)
    x = 1.0 * t - 0.35 * t**2  # walks +x, turns back, ends behind the start
    tp = training_paths([_track(1, t, x, np.zeros_like(t)), _arc_track(2, 0.0, 1.0)])
    assert tp.n_candidates == 2 and tp.n_backward == 1
    np.testing.assert_array_equal(tp.ped_id, [2])
    paths, ids, t0, pose = path_windows([resample_track(_arc_track(2, 0.0, 1.0))], stride=0.5)
    # 61 samples, windows of 49 starting every 5 samples: 0, 5, 10.
    np.testing.assert_array_equal(ids, [2, 2, 2])
    np.testing.assert_allclose(t0, [0.0, 0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose(pose[:, 2], 1.0, atol=1e-9)
    with pytest.raises(ValueError, match="stride=0"):
        path_windows([], stride=0)


def test_class_observations_drop_the_origin():
    tp = training_paths([_arc_track(i, c, 0.0) for i, c in enumerate([0.0, 0.1, -0.1, 0.12])])
    obs = class_observations(tp)
    assert {k: len(v) for k, v in obs.items()} == {"S": 48, "R": 48, "L": 96}
    assert not np.any(np.all(obs["L"] == 0, axis=1))
    with_origin = class_observations(tp, include_origin=True)
    assert len(with_origin["L"]) == 98


def test_prediction_windows_constant_velocity():
    v = np.array([0.9, -0.6])
    t = np.arange(25) * 0.4
    tracks = [_track(5, t, 1 + v[0] * t, -2 + v[1] * t), _track(6, t[:19], t[:19], 0 * t[:19])]
    w = prediction_windows(tracks, horizons=(1.0, 2.5, 4.8))
    assert len(w) == 25 - 20 + 1  # the 19-annotation track is too short
    np.testing.assert_allclose(w.t0, t[7:13])
    np.testing.assert_allclose(w.pose[:, 2], np.arctan2(v[1], v[0]))
    np.testing.assert_allclose(w.speed, np.hypot(*v))
    np.testing.assert_allclose(w.last_velocity, np.tile(v, (len(w), 1)))
    # Straight at constant speed: p = (|v| h, 0) in the human frame.
    expect = np.stack([np.hypot(*v) * w.horizons, np.zeros(3)], -1)
    np.testing.assert_allclose(w.future_hf, np.broadcast_to(expect, w.future_hf.shape), atol=1e-9)
    np.testing.assert_allclose(w.future[:, -1], w.future_at[:, -1], atol=1e-9)
    assert w.observed.shape == (6, 8, 2) and w.future.shape == (6, 12, 2)
    sub = w.select(w.t0 > 3.9)
    assert len(sub) == 3 and sub.horizons.shape == (3,)


def test_prediction_windows_bad_arguments():
    tracks = [_arc_track(1, 0.0, 0.0, duration=10)]
    with pytest.raises(ValueError, match="horizons"):
        prediction_windows(tracks, horizons=(1.0, 5.0))
    with pytest.raises(ValueError, match="heading_lag"):
        prediction_windows(tracks, obs_len=2, heading_lag=2)
    with pytest.raises(ValueError, match="no track has 40"):
        prediction_windows(tracks, obs_len=20, pred_len=20)


# ---- the real dataset ----------------------------------------------------------------------


@pytest.mark.biwi
def test_real_eth_training_paths(biwi_dir):
    eth = load_biwi("eth", biwi_dir)
    tp = training_paths(eth)
    # One window per pedestrian annotated for at least 4.8 s (13 annotations).
    assert tp.n_candidates == sum(len(tr) >= 13 for tr in eth.tracks.values()) == 328
    counts = tp.counts()
    assert sum(counts.values()) == 328 - tp.n_backward
    assert tp.n_backward < 20
    # "approximately the same cardinality" (paper), about 130/100/98 (method §9)
    assert all(90 <= n <= 135 for n in counts.values()), counts
    assert np.all(tp.paths[..., 0] >= 0)
    np.testing.assert_allclose(tp.paths[:, 0], 0.0, atol=1e-12)
    # Walking speed over the 4.8 s: about 1.4 m/s (SOURCE.md: median 1.5 m/s on ETH).
    assert 1.1 < np.median(tp.paths[:, -1, 0] / 4.8) < 1.6


@pytest.mark.biwi
def test_real_hotel_prediction_windows(biwi_dir):
    hotel = load_biwi("hotel", biwi_dir)
    w = prediction_windows(hotel)
    assert len(w) == sum(max(0, len(tr) - 19) for tr in hotel.tracks.values())
    # Horizons 2 s and 4 s fall on annotations 5 and 10: the spline passes through them.
    np.testing.assert_allclose(w.future_at[:, 1], w.future[:, 4], atol=1e-9)
    np.testing.assert_allclose(w.future_at[:, 3], w.future[:, 9], atol=1e-9)
    assert np.all(np.isfinite(w.future_hf)) and np.all(np.isfinite(w.pose))
