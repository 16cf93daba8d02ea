"""BIWI loader (method §9, §11): synthetic folders always, the real dataset through ``biwi_dir``."""

from __future__ import annotations

import numpy as np
import pytest

from hrdanger.datasets import (
    BiwiFormatError,
    data_dir,
    load_biwi,
    load_recording,
    resample_track,
)
from hrdanger.datasets import (
    Track as _Track,
)

# A hand-made homography on (row, col, 1): world x = 0.01 col + 1, world y = -0.02 row + 3.
_H = np.array([[0.0, 0.01, 1.0], [-0.02, 0.0, 3.0], [0.0, 0.0, 1.0]])

_MAP_XML = """<?xml version="1.0" encoding="utf-8"?>
<Trial xmlns="https://github.com/amiryanj/OpenTraj">
  <obstacles><obstacle><TrialObstacle>
    <Lines>
      <Line x1="0" y1="0" x2="1" y2="0" thickness="1" />
      <Line x1="1" y1="0" x2="1" y2="2" thickness="1" />
      <Line x1="1" y1="2" x2="0" y2="0" thickness="1" />
      <Line x1="5" y1="5" x2="6" y2="5" thickness="1" />
      <Line x1="6" y1="5" x2="6" y2="7" thickness="1" />
      <Line x1="9" y1="9" x2="9" y2="10" thickness="1" />
    </Lines>
    <Circles><Circle x="2.5" y="-1.0" radius="0.2" /></Circles>
  </TrialObstacle></obstacle></obstacles>
</Trial>
"""


def _obsmat_row(frame, pid, x, y, vx=0.0, vy=0.0):
    return f"{frame:.7e} {pid:.7e} {x:.7e} 0.0000000e+00 {y:.7e} {vx:.7e} 0.0 {vy:.7e}\n"


def _write_sequence(root, rows, name="seq_hotel", h=_H, map_xml=_MAP_XML):
    seq = root / name
    seq.mkdir(parents=True)
    (seq / "obsmat.txt").write_text("".join(rows))
    np.savetxt(seq / "H.txt", h)
    (seq / "map.xml").write_text(map_xml)
    return seq


def _two_walkers(step=10):
    # Pedestrian 7 walks +x at 1.25 m/s from frame 100; pedestrian 3 stands still, then walks +y.
    rows = [_obsmat_row(100 + step * i, 7, 0.5 * i, 1.0, 1.25, 0.0) for i in range(6)]
    rows += [_obsmat_row(120 + step * i, 3, 2.0, 0.0) for i in range(3)]
    rows += [_obsmat_row(120 + step * (i + 2), 3, 2.0, 0.5 * i, 0.0, 1.25) for i in range(1, 4)]
    return rows


def test_synthetic_sequence_fields(tmp_path):
    _write_sequence(tmp_path, _two_walkers())
    seq = load_biwi("hotel", tmp_path)
    assert seq.name == "hotel" and seq.fps == 25.0
    assert sorted(seq.tracks) == [3, 7]
    t7 = seq.tracks[7]
    np.testing.assert_array_equal(t7.frame, 100 + 10 * np.arange(6))
    np.testing.assert_allclose(t7.t, 0.4 * np.arange(6), atol=1e-12)  # first frame is 100
    np.testing.assert_allclose(t7.xy, np.c_[0.5 * np.arange(6), np.ones(6)])
    np.testing.assert_allclose(seq.tracks[3].t[0], 0.8)
    assert seq.obsmat.shape == (12, 8)
    np.testing.assert_array_equal(seq.frames, np.unique(seq.obsmat[:, 0]))
    assert seq.bounds == ((0.0, 2.5), (0.0, 1.5))
    # One closed triangle, two open chains, one disc.
    assert len(seq.polygons) == 1
    np.testing.assert_allclose(seq.polygons[0], [[0, 0], [1, 0], [1, 2]])
    assert [p.shape for p in seq.polylines] == [(3, 2), (2, 2)]
    assert seq.lines.shape == (6, 2, 2)
    assert seq.circles == [(2.5, -1.0, 0.2)]


def test_frame_step_sets_fps(tmp_path):
    # ETH-like: annotations every 6 frames are 0.4 s apart, so the clock runs at 15 fps.
    _write_sequence(tmp_path, _two_walkers(step=6), name="seq_eth")
    seq = load_biwi("eth", tmp_path)
    assert seq.fps == 15.0
    np.testing.assert_allclose(np.diff(seq.tracks[7].t), 0.4, atol=1e-12)


def test_homography_hand_worked(tmp_path):
    _write_sequence(tmp_path, _two_walkers())
    seq = load_biwi("hotel", tmp_path)
    # Pixel (u=col=200, v=row=50): x = 0.01*200 + 1 = 3, y = -0.02*50 + 3 = 2.
    np.testing.assert_allclose(seq.image_to_world([200.0, 50.0]), [3.0, 2.0])
    np.testing.assert_allclose(seq.world_to_image([[3.0, 2.0], [1.0, 3.0]]), [[200, 50], [0, 0]])
    uv = np.random.default_rng(0).uniform(0, 500, size=(4, 5, 2))
    np.testing.assert_allclose(seq.world_to_image(seq.image_to_world(uv)), uv, atol=1e-9)


@pytest.mark.parametrize(
    ("bad_line", "needle"),
    [
        ("1 2 3 4 5 6 7\n", "expected 8 numbers, found 7"),
        ("1 2 3 0 4 five 0 6\n", "not a number"),
        ("1 2 nan 0 4 5 0 6\n", "NaN or infinite"),
    ],
)
def test_malformed_row_names_file_and_line(tmp_path, bad_line, needle):
    rows = _two_walkers()
    rows.insert(4, bad_line)
    seq = _write_sequence(tmp_path, rows)
    with pytest.raises(BiwiFormatError) as err:
        load_biwi("hotel", tmp_path)
    msg = str(err.value)
    assert str(seq / "obsmat.txt") in msg and "line 5" in msg and needle in msg
    assert isinstance(err.value, ValueError)


def test_malformed_homography_and_map(tmp_path):
    seq = _write_sequence(tmp_path, _two_walkers())
    (seq / "H.txt").write_text("1 0 0\n0 1 0\n")
    with pytest.raises(BiwiFormatError, match="H.txt: expected 3 rows"):
        load_biwi("hotel", tmp_path)
    np.savetxt(seq / "H.txt", _H)
    (seq / "map.xml").write_text('<Trial><Circle x="1" y="2" radius="-1" /></Trial>')
    with pytest.raises(BiwiFormatError, match="map.xml: bad circle"):
        load_biwi("hotel", tmp_path)
    (seq / "map.xml").write_text("<Trial><Circle x='1' y='2' radius='0.2'></Trial>")
    with pytest.raises(BiwiFormatError, match=r"map.xml, line 1: malformed XML"):
        load_biwi("hotel", tmp_path)


def test_duplicate_annotation_is_an_error(tmp_path):
    rows = _two_walkers() + [_obsmat_row(110, 7, 9.0, 9.0)]
    _write_sequence(tmp_path, rows)
    with pytest.raises(BiwiFormatError, match="pedestrian 7 annotated twice in frame 110"):
        load_biwi("hotel", tmp_path)


def test_data_dir_argument_environment_and_errors(tmp_path, monkeypatch):
    assert data_dir(tmp_path) == tmp_path
    monkeypatch.setenv("HRDANGER_DATA", str(tmp_path))
    assert data_dir() == tmp_path
    monkeypatch.delenv("HRDANGER_DATA")
    with pytest.raises(ValueError, match="HRDANGER_DATA"):
        data_dir()
    with pytest.raises(FileNotFoundError, match="nowhere"):
        data_dir(tmp_path / "nowhere")
    with pytest.raises(ValueError, match="sequence='zara'"):
        load_biwi("zara", tmp_path)
    with pytest.raises(FileNotFoundError, match="obsmat.txt"):
        load_biwi("eth", tmp_path)


def test_resample_reproduces_cubic_motion():
    # Not-a-knot cubic interpolation is exact for cubic polynomials: an independent reference.
    t = 0.4 * np.arange(10) + 1.2
    x = 0.3 + 1.1 * t - 0.05 * t**2 + 0.004 * t**3
    y = -2.0 + 0.2 * t + 0.03 * t**2 - 0.002 * t**3
    track = _Track(ped_id=1, frame=np.arange(10) * 10, t=t, xy=np.c_[x, y])
    r = resample_track(track, dt=0.1, smoothing=0.0)
    assert len(r.t) == 37
    np.testing.assert_allclose(r.t, 1.2 + 0.1 * np.arange(37), atol=1e-12)
    tt = r.t
    np.testing.assert_allclose(
        r.xy,
        np.c_[
            0.3 + 1.1 * tt - 0.05 * tt**2 + 0.004 * tt**3,
            -2.0 + 0.2 * tt + 0.03 * tt**2 - 0.002 * tt**3,
        ],
        atol=1e-10,
    )
    vx = 1.1 - 0.1 * tt + 0.012 * tt**2
    vy = 0.2 + 0.06 * tt - 0.006 * tt**2
    np.testing.assert_allclose(r.velocity, np.c_[vx, vy], atol=1e-9)
    np.testing.assert_allclose(r.heading, np.arctan2(vy, vx), atol=1e-9)


def test_resample_smoothing_keeps_constant_velocity(tmp_path):
    _write_sequence(tmp_path, _two_walkers())
    seq = load_biwi("hotel", tmp_path)
    walker = resample_track(seq.tracks[7])
    # A symmetric, renormalised kernel leaves a constant velocity unchanged.
    np.testing.assert_allclose(walker.velocity, np.tile([1.25, 0.0], (len(walker.t), 1)), atol=1e-9)
    np.testing.assert_allclose(walker.heading, 0.0, atol=1e-9)


def test_resample_still_start_takes_first_walking_heading():
    # Stands for 2 s, then walks +y at 1.25 m/s. Without smoothing the cubic spline rings
    # backwards (-y) before the start; the smoothed velocity does not, and the still samples take
    # the walking heading.
    i = np.arange(10)
    t = 0.4 * i
    track = _Track(ped_id=3, frame=i, t=t, xy=np.c_[np.full(10, 2.0), 0.5 * np.maximum(i - 5, 0)])
    raw = resample_track(track, smoothing=0.0)
    assert raw.velocity[:, 1].min() < -0.1
    r = resample_track(track)
    still = np.hypot(*r.velocity.T) < 0.1
    assert still[:10].all()
    np.testing.assert_allclose(r.heading, np.pi / 2, atol=1e-6)


def test_resample_heading_held_after_stop():
    t = 0.4 * np.arange(12)
    x = np.minimum(t, 2.0)  # walks +x at 1 m/s, stops at t = 2 s
    y = np.zeros_like(t)
    track = _Track(ped_id=1, frame=np.arange(12), t=t, xy=np.c_[x, y])
    r = resample_track(track)
    still = np.hypot(*r.velocity.T) < 0.1
    assert still[-5:].all()
    np.testing.assert_allclose(r.heading[still & (r.t > 2.0)], r.heading[~still][-1])
    assert np.all(np.abs(r.heading) < 0.2)


def test_resample_short_tracks_and_bad_arguments():
    one = _Track(ped_id=1, frame=np.array([5]), t=np.array([2.0]), xy=np.array([[1.0, 2.0]]))
    r = resample_track(one)
    assert r.t.shape == (1,) and r.heading[0] == 0.0 and np.all(r.velocity == 0)
    two = _Track(
        ped_id=2, frame=np.arange(2), t=np.array([0.0, 0.4]), xy=np.array([[0, 0], [0, -0.4]])
    )
    r = resample_track(two)
    np.testing.assert_allclose(r.xy[:, 1], -np.arange(5) * 0.1, atol=1e-12)
    np.testing.assert_allclose(r.heading, -np.pi / 2)
    with pytest.raises(ValueError, match="dt=0"):
        resample_track(two, dt=0)
    with pytest.raises(ValueError, match="smoothing=-1"):
        resample_track(two, smoothing=-1)


# ---- the real dataset ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def hotel(biwi_dir):
    return load_biwi("hotel", biwi_dir)


@pytest.fixture(scope="module")
def eth(biwi_dir):
    return load_biwi("eth", biwi_dir)


@pytest.mark.biwi
def test_real_counts_and_extent(hotel, eth):
    # Counts and ranges stated by the dataset's own description (its SOURCE.md).
    assert hotel.obsmat.shape == (6544, 8) and len(hotel.tracks) == 390
    assert eth.obsmat.shape == (8908, 8) and len(eth.tracks) == 360
    (x0, x1), (y0, y1) = hotel.bounds
    np.testing.assert_allclose([x0, x1, y0, y1], [-3.3, 4.4, -10.3, 4.3], atol=0.05)
    (x0, x1), (y0, y1) = eth.bounds
    np.testing.assert_allclose([x0, x1, y0, y1], [-7.4, 13.9, -3.3, 13.3], atol=0.05)
    assert sum(len(t) for t in hotel.tracks.values()) == 6544
    assert hotel.fps == 25.0 and eth.fps == 15.0


@pytest.mark.biwi
@pytest.mark.parametrize("name", ["hotel", "eth"])
def test_real_time_base_matches_velocity_columns(name, hotel, eth):
    # The obsmat velocity columns are position differences over 0.4 s; our clock must agree.
    seq = {"hotel": hotel, "eth": eth}[name]
    ratios = []
    for tr in seq.tracks.values():
        rows = seq.obsmat[seq.obsmat[:, 1] == tr.ped_id]
        rows = rows[np.argsort(rows[:, 0])]
        if len(tr) < 3:
            continue
        speed_cols = np.hypot(rows[:-1, 5], rows[:-1, 7])
        speed_t = np.linalg.norm(np.diff(tr.xy, axis=0), axis=1) / np.diff(tr.t)
        ok = speed_cols > 0.5
        ratios.append(speed_t[ok] / speed_cols[ok])
    assert abs(np.median(np.concatenate(ratios)) - 1.0) < 0.02


@pytest.mark.biwi
def test_real_homography_order_and_obstacles(hotel, eth):
    for seq in (hotel, eth):
        mask = seq.obstacle_mask()
        uv = np.rint(seq.world_to_image(seq.obsmat[:, [2, 4]])).astype(int)
        rows, cols = (
            np.clip(uv[:, 1], 0, mask.shape[0] - 1),
            np.clip(uv[:, 0], 0, mask.shape[1] - 1),
        )
        # Walked positions are free space: almost no annotation lands on an obstacle pixel.
        assert np.mean(mask[rows, cols] > 0.5) < 0.005
        xy = seq.obsmat[:200, [2, 4]]
        np.testing.assert_allclose(seq.image_to_world(seq.world_to_image(xy)), xy, atol=1e-9)
    # Hotel: a bench quadrilateral and three poles of radius 0.2 m, all on obstacle pixels.
    assert len(hotel.polygons) == 1 and hotel.polygons[0].shape == (4, 2)
    assert len(hotel.circles) == 3 and all(r == 0.2 for _, _, r in hotel.circles)
    mask = hotel.obstacle_mask()
    for cx, cy, _ in hotel.circles:
        u, v = np.rint(hotel.world_to_image([cx, cy])).astype(int)
        assert mask[v - 3 : v + 4, u - 3 : u + 4].mean() > 0.5
    u, v = np.rint(hotel.world_to_image(hotel.polygons[0].mean(axis=0))).astype(int)
    assert mask[v, u] > 0.5
    # ETH: three open wall chains, no closed polygon.
    assert eth.polygons == [] and len(eth.polylines) == 3
    assert hotel.reference_image().shape == (576, 720, 3)
    assert eth.reference_image().shape == (480, 640, 3)


@pytest.mark.biwi
def test_real_resampled_hotel_tracks_share_ticks(hotel):
    for tr in list(hotel.tracks.values())[:50]:
        r = resample_track(tr)
        k = r.t / 0.1
        np.testing.assert_allclose(k, np.rint(k), atol=1e-6)
        assert np.all(np.isfinite(r.heading)) and np.all(np.isfinite(r.xy))
        # The spline passes through every annotation.
        idx = np.rint((tr.t - tr.t[0]) / 0.1).astype(int)
        np.testing.assert_allclose(r.xy[idx], tr.xy, atol=1e-9)


# ---- the UCY scenes (BIWI layout) ------------------------------------------------------------

_UCY = {  # SOURCE.md of the UCY folder: people; the obsmat rows counted here
    "ucy-zara01": 148,
    "ucy-zara02": 204,
    "ucy-students03": 428,
}


@pytest.fixture(scope="module")
def ucy(data_root, ucy_dir):
    return {scene: load_recording(scene, data_root) for scene in _UCY}


def test_real_ucy_counts_and_time_base(ucy):
    for scene, people in _UCY.items():
        rec = ucy[scene]
        assert rec.scene == scene and rec.name == scene.removeprefix("ucy-")
        assert len(rec.tracks) == people
        # Every 10 frames of a 25 fps video: 0.4 s, as BIWI Hotel.
        assert rec.fps == 25.0
        # The velocity columns are position differences over 0.4 s.
        rows = rec.obsmat[np.lexsort((rec.obsmat[:, 0], rec.obsmat[:, 1]))]
        same = (np.diff(rows[:, 1]) == 0) & (np.diff(rows[:, 0]) == 10)
        step = np.hypot(*np.diff(rows[:, [2, 4]], axis=0)[same].T) / 0.4
        cols = np.hypot(rows[:-1, 5], rows[:-1, 7])[same]
        ok = cols > 0.5
        assert abs(np.median(step[ok] / cols[ok]) - 1.0) < 0.02
    assert ucy["ucy-students03"].lines.shape == (0, 2, 2)  # no map.xml for students03


def _image_points(rec, order):
    """Annotated positions through ``H.txt``'s inverse, as ``(col, row)``, in one pixel order."""
    p = np.c_[rec.obsmat[:, [2, 4]], np.ones(len(rec.obsmat))] @ np.linalg.inv(rec.H).T
    p = p[:, :2] / p[:, 2:]
    return p[:, ::-1] if order == "row-col" else p


def _inside_frame(rec, order):
    img = rec.reference_image()
    u, v = _image_points(rec, order).T
    return np.mean((v >= 0) & (v < img.shape[0]) & (u >= 0) & (u < img.shape[1]))


def test_real_ucy_homography_order(ucy):
    from matplotlib.path import Path as MplPath

    # zara01: H.txt acts on (row, col, 1), as BIWI's. Independent check: static.txt outlines
    # the shop front and the parked car in pixels (col, row); walked positions stay off it in
    # that order (0.2 %), not in the other (12 %).
    zara01 = ucy["ucy-zara01"]
    static = MplPath(np.loadtxt(zara01.path / "static.txt"))
    assert static.contains_points(_image_points(zara01, "row-col")).mean() < 0.005
    assert static.contains_points(_image_points(zara01, "col-row")).mean() > 0.1
    assert _inside_frame(zara01, "row-col") > 0.99 and zara01.homography_fits
    # zara02 and students03: neither order puts their tracks in the frame (their obsmat.txt is
    # in another world frame than their H.txt), which HOMOGRAPHY_FITS records.
    for scene in ("ucy-zara02", "ucy-students03"):
        rec = ucy[scene]
        assert max(_inside_frame(rec, "row-col"), _inside_frame(rec, "col-row")) < 0.5
        assert not rec.homography_fits
        assert rec.reference_image().shape == (576, 720, 3)
    xy = zara01.obsmat[:100, [2, 4]]
    np.testing.assert_allclose(zara01.image_to_world(zara01.world_to_image(xy)), xy, atol=1e-9)
