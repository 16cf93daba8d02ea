"""The benchmark's scenario rule (planner.sim.scenarios) and its recorded scenes."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path as MPath

from planner.constants import ROBOT_RADIUS
from planner.sim import scenarios, scenes
from planner.sim.scenes import Crowd


def _walkers(direction, n=40, seed=0):
    rng = np.random.default_rng(seed)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    tracks = []
    for i in range(n):
        sign = 1 if i % 2 else -1  # both ways along the flow
        start = rng.uniform(-3, 3, 2) - sign * 6 * d
        v = sign * 1.3 * d + rng.normal(0, 0.05, 2)
        k = np.arange(100)[:, None] * 0.1
        xy = start + k * v
        tracks.append((i, 0.5 * i, xy, np.full(100, np.arctan2(v[1], v[0])), np.tile(v, (100, 1))))
    return Crowd.from_tracks(tracks)


def _scene(crowd, name="test"):
    lo, hi = crowd.xy.min(axis=0), crowd.xy.max(axis=0)
    return scenes.Scene(
        name=name,
        bounds=(lo[0], hi[0], lo[1], hi[1]),
        polygons=(),
        circles=np.zeros((0, 3)),
        crowd=crowd,
        start=np.zeros(2),
        goal=np.zeros(2),
        t0=0.0,
        time_limit=5.0,
    )


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.6, 0.8), (-0.2, 1.0)])
def test_flow_axis_is_the_walking_direction(direction):
    scene = _scene(_walkers(direction))
    u, w, _, _ = scenarios.flow_axes(scene)
    d = np.asarray(direction) / np.linalg.norm(direction)
    assert abs(abs(u @ d) - 1.0) < 2e-3 and abs(u @ w) < 1e-12


def test_pairs_cross_the_flow_and_are_stable():
    scene = _scene(_walkers((0.6, 0.8)))
    u, w, _, (w_lo, w_hi) = scenarios.flow_axes(scene)
    few = scenarios.draw_scenarios(scene, 3, seeds=(0, 1), time_limit=2.0)
    more = scenarios.draw_scenarios(scene, 6, seeds=(0, 1), time_limit=2.0)
    # adding pairs changes none of the first ones
    assert few == [s for s in more if s.pair < 3]
    for s in more:
        a, b = np.array(s.start), np.array(s.goal)
        # from one side of the walked area to the other, across the flow
        assert abs((b - a) @ w) == pytest.approx(w_hi - w_lo - 2 * scenarios.EDGE, abs=2e-3)
        assert abs((b - a) @ u) <= scenarios.SPREAD + 1e-9
        assert s.planner_seed == 1000 * s.seed + s.pair
        assert scene.inside_bounds(a, ROBOT_RADIUS) and scene.inside_bounds(b, ROBOT_RADIUS)


def test_bad_input():
    scene = _scene(_walkers((1.0, 0.0)))
    with pytest.raises(ValueError, match="time_limit 100 s is too long"):
        scenarios.draw_scenarios(scene, 1, time_limit=100.0)
    with pytest.raises(ValueError, match="n_pairs must be >= 0"):
        scenarios.draw_scenarios(scene, -1)


# --- the recorded scenes --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recorded(data_root, ucy_dir):
    return {name: scenes.load_scene(name, data_root) for name in scenes.RECORDED_SCENES}


def test_recorded_scenes_load_with_bounds_around_the_tracks(recorded):
    for name, scene in recorded.items():
        x0, x1, y0, y1 = scene.bounds
        xy = scene.crowd.xy
        assert scene.name == name
        # the box of the annotations, rounded out; the spline resampling may overshoot a little
        assert np.mean(scene.inside_bounds(xy)) > 0.995, name
        scene.check_free(scene.start, "start")  # the default run, pair 0 of the rule
        scene.check_free(scene.goal, "goal")


def test_static_obstacles_agree_with_the_tracks(recorded):
    # an obstacle used by a scene holds the recorded positions of at most one person (the one
    # who walks into the Zara shop), and no recorded step crosses a wall of ETH
    for name, scene in recorded.items():
        c = scene.crowd
        for poly in scene.polygons:
            inside = MPath(poly).contains_points(c.xy)
            people = {
                int(np.searchsorted(c.offset, i, side="right") - 1) for i in np.flatnonzero(inside)
            }
            assert len(people) <= 1, (name, len(people))
    expected = {
        "biwi-hotel": 1,
        "biwi-eth": 4,
        "ucy-zara01": 2,
        "ucy-zara02": 1,
        "ucy-students03": 0,
    }
    assert {n: len(s.polygons) for n, s in recorded.items()} == expected


def _tracks_crossing(scene) -> set[int]:
    """Tracks of which one recorded 0.1 s step properly crosses an edge of a static polygon."""
    c = scene.crowd
    a, b, who = [], [], []
    for i in range(len(c.ids)):
        xy = c.xy[c.offset[i] : c.offset[i] + c.length[i]]
        a.append(xy[:-1])
        b.append(xy[1:])
        who.append(np.full(len(xy) - 1, i))
    a, b, who = np.concatenate(a), np.concatenate(b), np.concatenate(who)

    def side(u, v, w):
        cross = (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1])
        return np.sign(cross - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0]))

    hit = set()
    for poly in scene.polygons:
        for p, q in zip(poly, np.roll(poly, -1, axis=0)):
            proper = (side(p, q, a) * side(p, q, b) < 0) & (side(a, b, p) * side(a, b, q) < 0)
            hit |= set(who[proper].tolist())
    return hit


def test_no_recorded_step_crosses_a_wall(recorded):
    # the walls of ETH stand where nobody walks through; elsewhere at most the one person whose
    # positions lie inside an outline (above: the Zara shopper), and in zara01 the track that
    # clips the parked car's corner (docs/simulation.md)
    crossing = {name: len(_tracks_crossing(s)) for name, s in recorded.items()}
    assert crossing["biwi-eth"] == 0 and crossing["ucy-students03"] == 0
    assert crossing["biwi-hotel"] <= 1 and crossing["ucy-zara02"] <= 1
    assert crossing["ucy-zara01"] <= 2


def test_zara02_shift_aligns_it_with_zara01(recorded):
    # zara02's tracks moved by -ZARA02_SHIFT land where zara01's people walk: the occupied
    # 0.5 m cells overlap far better than without the shift (the shift's evidence)
    def cells(xy):
        return {tuple(v) for v in np.floor(xy / 0.5).astype(int)}

    z1 = cells(recorded["ucy-zara01"].crowd.xy)
    xy2 = recorded["ucy-zara02"].crowd.xy
    moved = cells(xy2 - np.asarray(scenes.ZARA02_SHIFT))
    raw = cells(xy2)
    jac = len(z1 & moved) / len(z1 | moved)
    assert jac > 0.7 and jac > 5 * len(z1 & raw) / len(z1 | raw)


def test_missing_scene_files_name_them(tmp_path):
    (tmp_path / "biwi" / "seq_hotel").mkdir(parents=True)
    with pytest.raises(ValueError, match="ucy-zara01"):
        scenes.load_scene("ucy-zara01", tmp_path)
