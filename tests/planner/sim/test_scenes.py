"""Scenes: the synthetic sidewalk, the BIWI Hotel replay and the geometry they answer."""

import numpy as np
import pytest

from planner import Disc, Polygon
from planner.sim import scenes


def test_crowd_state_matches_per_track_lookup():
    crowd = scenes.synthetic_crowd(seed=3, duration=40.0)
    for t in (0.0, 7.3, 19.9, 33.0):
        index, poses, vel = crowd.state(t)
        k = int(round(t / crowd.dt))
        expected = []
        for i in range(crowd.ids.size):
            j = k - crowd.k0[i]
            if 0 <= j < crowd.length[i]:
                row = crowd.offset[i] + j
                expected.append((i, *crowd.xy[row], crowd.heading[row], *crowd.velocity[row]))
        expected = np.array(expected).reshape(-1, 6)
        np.testing.assert_array_equal(index, expected[:, 0].astype(int))
        np.testing.assert_array_equal(poses, expected[:, 1:4])
        np.testing.assert_array_equal(vel, expected[:, 4:6])


def test_synthetic_sidewalk_is_deterministic_by_seed():
    a, b, c = scenes.sidewalk(seed=1), scenes.sidewalk(seed=1), scenes.sidewalk(seed=2)
    np.testing.assert_array_equal(a.crowd.xy, b.crowd.xy)
    assert a.crowd.xy.shape != c.crowd.xy.shape or not np.array_equal(a.crowd.xy, c.crowd.xy)


def test_synthetic_pedestrians_walk_clear_of_the_furniture_with_consistent_headings():
    scene = scenes.sidewalk(seed=0)
    crowd = scene.crowd
    # Half a shoulder width clear of the bench and poles: no one walks through the furniture.
    assert np.min(scene.static_clearance(crowd.xy)) > 0.25
    speed = np.linalg.norm(crowd.velocity, axis=1)
    assert np.all((speed > 0.7) & (speed < 2.0))
    np.testing.assert_allclose(
        crowd.heading, np.arctan2(crowd.velocity[:, 1], crowd.velocity[:, 0]), atol=1e-12
    )
    # Positions and velocities agree: finite differences of xy match the velocity to O(dt^2).
    for i in range(crowd.ids.size):
        sl = slice(crowd.offset[i], crowd.offset[i] + crowd.length[i])
        p, v = crowd.xy[sl], crowd.velocity[sl]
        if len(p) > 2:
            fd = (p[2:] - p[:-2]) / (2 * crowd.dt)
            assert np.median(np.linalg.norm(fd - v[1:-1], axis=1)) < 0.05
    # Busy like Hotel: several people in view on average.
    counts = [len(crowd.state(t)[0]) for t in np.arange(20.0, 100.0, 1.0)]
    assert 2.0 < np.mean(counts) < 15.0


def test_polygon_signed_distance_unit_square():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    pts = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 2.0], [0.5, 0.9], [-0.3, -0.4]])
    expected = [-0.5, 1.0, np.sqrt(2.0), -0.1, 0.5]
    np.testing.assert_allclose(scenes.polygon_signed_distance(pts, square), expected, atol=1e-12)
    # Orientation does not matter.
    np.testing.assert_allclose(
        scenes.polygon_signed_distance(pts, square[::-1]), expected, atol=1e-12
    )


def test_check_free_names_the_argument():
    scene = scenes.sidewalk()
    pole = scene.circles[0, :2]
    with pytest.raises(ValueError, match=r"^start .* inside a static obstacle"):
        scene.check_free(pole, "start")
    with pytest.raises(ValueError, match=r"^goal .* outside the map"):
        scene.check_free((50.0, 0.0), "goal")
    with pytest.raises(ValueError, match="^goal must be two finite numbers"):
        scene.check_free((np.nan, 0.0), "goal")
    np.testing.assert_array_equal(scene.check_free(scene.start, "start"), scene.start)
    scene.check_free(scene.goal, "goal")


def test_load_scene_unknown_name():
    with pytest.raises(ValueError, match="^scene must be one of"):
        scenes.load_scene("mall")


def test_biwi_missing_data_dir(tmp_path):
    with pytest.raises(
        ValueError, match="^data_dir lacks BIWI Hotel: .*seq_hotel/obsmat.txt is missing"
    ):
        scenes.biwi_hotel(tmp_path)


@pytest.mark.biwi
def test_biwi_hotel_scene(biwi_dir):
    scene = scenes.biwi_hotel(biwi_dir)
    x0, x1, y0, y1 = scene.bounds
    assert 7.0 < x1 - x0 < 8.5 and 14.0 < y1 - y0 < 15.5  # "about 7 m x 14 m", method §10
    assert len(scene.polygons) == 1 and scene.circles.shape == (3, 3)
    np.testing.assert_allclose(scene.circles[:, 2], 0.2)
    scene.check_free(scene.start, "start")
    scene.check_free(scene.goal, "goal")
    # The replay passes through the annotations: at an annotated frame, a pedestrian's pose is its
    # obsmat row (frame numbers at 25 fps from the first annotated frame).
    raw = np.loadtxt(biwi_dir / "seq_hotel" / "obsmat.txt")
    f0 = raw[:, 0].min()
    rng = np.random.default_rng(0)
    for row in raw[rng.choice(len(raw), 25, replace=False)]:
        t = (row[0] - f0) / 25.0
        index, poses, _ = scene.crowd.state(t)
        ids = scene.crowd.ids[index]
        assert row[1] in ids
        np.testing.assert_allclose(poses[ids == row[1], :2][0], row[[2, 4]], atol=1e-9)
    assert scene.crowd.t_last == pytest.approx((raw[:, 0].max() - f0) / 25.0, abs=0.05)
    assert scene.world_to_image is not None and scene.reference_image is not None


def test_hotel_copy_matches_map_xml(biwi_dir):
    obs = scenes.hotel_from_map(biwi_dir / "seq_hotel" / "map.xml")
    polys = [o for o in obs if isinstance(o, Polygon)]
    discs = [o for o in obs if isinstance(o, Disc)]
    assert len(polys) == 1 and len(discs) == 3
    np.testing.assert_allclose(
        sorted(map(tuple, polys[0].vertices)), sorted(scenes.HOTEL_BENCH), atol=0
    )
    for d, (c, r) in zip(discs, scenes.HOTEL_POLES):
        np.testing.assert_allclose(d.center, c, atol=0)
        assert d.radius == r
    assert len(scenes.hotel_obstacles()) == 4
