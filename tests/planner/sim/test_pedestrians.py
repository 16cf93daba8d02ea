"""The people of a simulation behind the ``Pedestrians`` protocol: replayed and reactive."""

from __future__ import annotations

import types

import numpy as np
import pytest

from planner.sim import pedestrians as peds_mod
from planner.sim import scenes
from planner.sim.metrics import rectangle_surface_distance
from planner.sim.pedestrians import Pedestrians, ReplayPedestrians
from planner.sim.scenes import Crowd, sidewalk


@pytest.fixture(scope="module")
def crowd():
    return scenes.sidewalk(seed=0).crowd


def test_replay_is_the_recording(crowd):
    peds = ReplayPedestrians(crowd)
    assert isinstance(peds, Pedestrians)
    peds.reset(20.0)
    for k in range(40):
        ids, poses, vel = peds.state()
        index, want_poses, want_vel = crowd.state(20.0 + 0.1 * k)
        np.testing.assert_array_equal(ids, crowd.ids[index])
        np.testing.assert_array_equal(poses, want_poses)
        np.testing.assert_array_equal(vel, want_vel)
        peds.step(0.1, np.zeros(2), np.zeros(2))  # the robot is ignored
    with pytest.raises(ValueError, match="^dt must be finite"):
        peds.step(np.nan, None, None)


def test_max_present_is_the_most_at_once(crowd):
    peds = ReplayPedestrians(crowd)
    for t0, t1 in ((0.0, 5.0), (20.0, 40.0), (10.0, 10.0), (0.0, crowd.t_last)):
        counts = [len(crowd.state(0.1 * k)[0]) for k in range(crowd.tick(t0), crowd.tick(t1) + 1)]
        assert peds.max_present(t0, t1) == max(counts)
    assert peds.max_present(crowd.t_last + 10.0, crowd.t_last + 20.0) == 0


def _line_track(ped_id, t_first, start, velocity, n, dt=0.1):
    start, velocity = np.asarray(start, float), np.asarray(velocity, float)
    xy = start + np.arange(n)[:, None] * dt * velocity
    heading = np.full(n, np.arctan2(velocity[1], velocity[0]))
    return (ped_id, t_first, xy, heading, np.tile(velocity, (n, 1)))


def test_reactive_is_a_pedestrians():
    assert isinstance(peds_mod.ReactivePedestrians(sidewalk(seed=0).crowd), Pedestrians)


def test_a_lone_walker_keeps_to_a_straight_recording():
    # alone, on a straight constant-velocity track, the goal 2 s ahead gives the desired
    # velocity of the recording and the driving force is zero: the person is the recording
    crowd = Crowd.from_tracks([_line_track(5, 1.0, (0.0, 0.0), (1.2, 0.4), 60)])
    p = peds_mod.ReactivePedestrians(crowd)
    p.reset(1.0)
    for k in range(59):
        ids, poses, vel = p.state()
        assert ids.tolist() == [5]
        np.testing.assert_allclose(poses[0, :2], crowd.xy[k], atol=1e-5)
        np.testing.assert_allclose(vel[0], [1.2, 0.4], atol=1e-5)
        p.step(0.1, None, None)
    p.step(0.1, None, None)  # the track has ended: the person leaves
    assert p.state()[0].size == 0


def test_people_enter_at_their_first_recorded_tick():
    crowd = Crowd.from_tracks(
        [_line_track(1, 0.0, (0, 0), (1, 0), 20), _line_track(2, 1.0, (0, 5), (1, 0), 20)]
    )
    p = peds_mod.ReactivePedestrians(crowd)
    p.reset(0.0)
    seen = []
    for _ in range(15):
        seen.append(p.state()[0].tolist())
        p.step(0.1, None, None)
    assert seen[9] == [1] and seen[10] == [1, 2]
    np.testing.assert_allclose(p.state()[1][1, :2], crowd.xy[20 + 5], atol=1e-5)


def test_people_walking_at_a_standing_robot_never_overlap_it():
    # eight people walk straight at a robot standing at the origin, from all around, and two
    # more pass it closely: none of their rectangles ever touches the robot's disc
    tracks = []
    for i, ang in enumerate(np.linspace(0, 2 * np.pi, 8, endpoint=False)):
        d = np.array([np.cos(ang), np.sin(ang)])
        tracks.append(_line_track(i, 0.1 * i, 6 * d, -1.4 * d, 100))
    tracks.append(_line_track(20, 0.0, (-6, 0.3), (1.5, 0), 90))
    tracks.append(_line_track(21, 0.5, (6, -0.2), (-1.1, 0), 100))
    crowd = Crowd.from_tracks(tracks)
    robot = np.zeros(2)
    p = peds_mod.ReactivePedestrians(crowd)
    p.reset(0.0)
    worst = np.inf
    for _ in range(140):
        _, poses, _ = p.state()
        if len(poses):
            worst = min(worst, float(rectangle_surface_distance(robot[None], poses).min()))
        p.step(0.1, robot, np.zeros(2))
    assert worst > 0.0
    # the replayed people do walk through it (the case the reactive mode exists for)
    r = peds_mod.ReplayPedestrians(crowd)
    r.reset(0.0)
    worst = np.inf
    for _ in range(140):
        _, poses, _ = r.state()
        if len(poses):
            worst = min(worst, float(rectangle_surface_distance(robot[None], poses).min()))
        r.step(0.1)
    assert worst < 0.0


def _min_distance(crowd, peds, ids, ticks, dt=0.1):
    peds.reset(0.0)
    worst = np.inf
    for _ in range(ticks):
        got, poses, _ = peds.state()
        if set(ids) <= set(got.tolist()):
            a, b = (poses[got.tolist().index(i), :2] for i in ids)
            worst = min(worst, float(np.linalg.norm(a - b)))
        peds.step(dt, None, None)
    return worst


def test_reactive_ade_is_the_distance_to_the_recordings():
    # two people walking head-on along (almost) one line swerve round each other; a third,
    # far off, walks its line alone. reactive_ade against a brute force through the protocol:
    # each present person's pose beside the recording of the same id at the same tick
    tracks = [
        _line_track(1, 0.0, (-4.0, 0.0), (1.2, 0.0), 60),
        _line_track(2, 0.5, (4.0, 0.1), (-1.2, 0.0), 60),
        _line_track(3, 0.2, (0.0, 30.0), (0.0, 1.0), 40),
    ]
    crowd = Crowd.from_tracks(tracks)
    scene = types.SimpleNamespace(crowd=crowd, polygons=(), circles=None)
    got = peds_mod.reactive_ade(scene, 0.0, 6.0)
    p = peds_mod.ReactivePedestrians(crowd)
    p.reset(0.0)
    err, last = {}, {}
    for k in range(61):
        ids, poses, _ = p.state()
        index, recorded, _ = crowd.state(0.1 * k)
        rec = dict(zip(crowd.ids[index].tolist(), recorded[:, :2]))
        assert sorted(ids.tolist()) == sorted(rec)
        for i, pose in zip(ids.tolist(), poses):
            e = float(np.linalg.norm(pose[:2] - rec[i]))
            err.setdefault(i, []).append(e)
            last[i] = e
        p.step(0.1, None, None)
    every = np.concatenate([err[i] for i in sorted(err)])
    assert got["people"] == 3 and got["ticks"] == 61
    assert got["ade"] == pytest.approx(every.mean(), rel=1e-12)
    assert got["p95"] == pytest.approx(np.percentile(every, 95), rel=1e-12)
    assert got["fde"] == pytest.approx(np.mean(list(last.values())), rel=1e-12)
    # the lone walker is its recording (up to one float32 rounding a tick at |y| <= 34 m); the
    # two who meet leave theirs to pass farther apart than their recordings do (0.1 m)
    assert max(err[3]) <= 40 * float(np.spacing(np.float32(34.0)))
    assert max(err[1]) > 0 and max(err[2]) > 0
    replay = _min_distance(crowd, ReplayPedestrians(crowd), (1, 2), 61)
    react = _min_distance(crowd, peds_mod.ReactivePedestrians(crowd), (1, 2), 61)
    assert replay == pytest.approx(np.hypot(0.04, 0.1))  # at 3.6 s, x = 0.32 and 0.28
    assert react > replay


def test_keep_off_puts_people_on_the_circle():
    x = np.array([[0.1, 0.0], [2.0, 0.0], [0.0, 0.0]])
    v = np.array([[-1.0, 0.5], [-1.0, 0.0], [0.0, 0.0]])
    xn, vn = peds_mod.keep_off(x, v, np.zeros(2), 0.5)
    np.testing.assert_allclose(xn, [[0.5, 0.0], [2.0, 0.0], [0.5, 0.0]])
    np.testing.assert_allclose(vn, [[0.0, 0.5], [-1.0, 0.0], [0.0, 0.0]])


def test_reactive_people_keep_off_the_static_obstacles():
    scene = sidewalk(seed=1, duration=60.0)
    p = peds_mod.make_pedestrians("reactive", scene)
    p.reset(20.0)
    worst = np.inf
    for _ in range(100):
        _, poses, _ = p.state()
        if len(poses):
            worst = min(worst, float(scene.static_clearance(poses[:, :2]).min()))
        p.step(0.1, None, None)
    assert worst > 0.0


def test_bad_input():
    scene = sidewalk(seed=0, duration=30.0)
    with pytest.raises(ValueError, match="pedestrians must be one of replay, reactive; got 'x'"):
        peds_mod.make_pedestrians("x", scene)
    p = peds_mod.make_pedestrians("reactive", scene)
    p.reset(10.0)
    with pytest.raises(ValueError, match="dt must be a positive multiple"):
        p.step(0.05, None, None)
    with pytest.raises(ValueError, match="t0 must be finite"):
        p.reset(float("nan"))
