"""The reactive baselines (planner.baselines): social force and ORCA, driven by a small loop."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from planner.baselines import ORCANavigator, SocialForceNavigator
from planner.constants import V_MAX
from planner.obstacles import Disc, Polygon
from planner.sim.metrics import rectangle_surface_distance

BOUNDS = ((-6.0, 6.0), (-4.0, 4.0))


def drive(nav, start, walkers=(), ticks=120, dt=0.1):
    """Robot and constant-velocity walkers ``(x, y, vx, vy)``; returns the robot's positions,
    commands and the least surface distance to a walker."""
    xy = np.asarray(start, float)
    walkers = np.asarray(walkers, float).reshape(-1, 4)
    out, cmds, worst = [xy.copy()], [], np.inf
    for k in range(ticks):
        t = k * dt
        pos = walkers[:, :2] + t * walkers[:, 2:]
        heading = np.arctan2(walkers[:, 3], walkers[:, 2])
        poses = np.concatenate([pos, heading[:, None]], axis=1)
        if len(poses):
            worst = min(worst, float(rectangle_surface_distance(xy[None], poses).min()))
        v = nav.step(t, xy, poses, humans_velocity=walkers[:, 2:])
        if nav.reached:
            break
        cmds.append(v)
        xy = xy + dt * np.asarray(v)
        out.append(xy.copy())
    return np.asarray(out), np.asarray(cmds), worst


@pytest.mark.parametrize("cls", [SocialForceNavigator, ORCANavigator])
def test_free_space_straight_to_the_goal(cls):
    nav = cls(BOUNDS, [], (4.0, 1.0))
    path, cmds, _ = drive(nav, (-4.0, -1.0))
    assert nav.reached
    assert np.all(np.linalg.norm(cmds, axis=1) <= V_MAX + 1e-6)
    # no one around: the path is the straight segment to the goal
    d = path - np.array([-4.0, -1.0])
    u = np.array([8.0, 2.0]) / np.hypot(8.0, 2.0)
    assert np.abs(d[:, 0] * u[1] - d[:, 1] * u[0]).max() < 1e-4


def test_orca_keeps_the_preferred_velocity_when_nothing_is_near():
    # ORCA changes a velocity only to leave a velocity obstacle: alone, the command is the
    # preferred velocity, straight to the goal at v_max (to RVO2's float32)
    nav = ORCANavigator(BOUNDS, [], (4.0, 0.0))
    v = nav.step(0.0, (-4.0, 0.0), np.zeros((0, 3)))
    np.testing.assert_allclose(v, [V_MAX, 0.0], rtol=1e-6)


@pytest.mark.parametrize("cls", [SocialForceNavigator, ORCANavigator])
def test_avoids_a_walker_coming_head_on(cls):
    # a walker who does not react comes head on: the robot evades sideways and passes far
    # closer to clear than a robot driving straight (whose disc overlaps the walker by 0.25 m). Both
    # still graze the walker: ORCA assumes the walker takes half of the avoidance, and the
    # social force's evasion term vanishes head on; neither is a guarantee with such walkers.
    nav = cls(BOUNDS, [], (5.0, 0.0))
    walker = [(5.0, 0.05, -1.3, 0.0)]
    path, cmds, worst = drive(nav, (-5.0, 0.0), walker)
    _, _, straight = drive(_Straight((5.0, 0.0)), (-5.0, 0.0), walker)
    assert nav.reached and straight < -0.2
    assert np.abs(path[:, 1]).max() > 0.3 and worst > straight + 0.2
    assert np.all(np.linalg.norm(cmds, axis=1) <= V_MAX + 1e-6)


class _Straight:
    """Straight to the goal at v_max, blind (the reference of the avoidance test)."""

    def __init__(self, goal):
        self.goal, self.reached = np.asarray(goal, float), False

    def step(self, t, xy, poses, humans_velocity=None):
        d = self.goal - xy
        self.reached = bool(np.linalg.norm(d) <= 0.2)
        return d / np.linalg.norm(d) * min(V_MAX, np.linalg.norm(d) / 0.1)


@pytest.mark.parametrize("cls", [SocialForceNavigator, ORCANavigator])
def test_keeps_off_static_obstacles(cls):
    wall = Polygon([(-0.3, -0.8), (0.3, -0.8), (0.3, 0.8), (-0.3, 0.8)])
    pole = Disc((2.5, 0.3), 0.2)
    nav = cls(BOUNDS, [wall, pole], (5.0, 0.3))
    path, _, _ = drive(nav, (-5.0, 0.2), ticks=200)
    gap_wall = np.array([wall.contains(p[None], 0.2)[0] for p in path])
    gap_pole = np.linalg.norm(path - pole.center, axis=1) - pole.radius
    assert not gap_wall.any() and gap_pole.min() >= 0.2 - 1e-6


def test_orca_command_depends_on_this_ticks_people_only():
    # ORCA is memoryless here: a tick's command after a crowded tick equals a fresh
    # navigator's on the same tick. (pyrvo's clear_agents leaves freed agents in RVO2's k-d
    # tree, so reusing one simulator across a crowd that shrinks reads freed memory.)
    rng = np.random.default_rng(3)
    goal, xy = (5.0, 0.0), np.array([-1.0, 0.0])
    crowd = np.column_stack([rng.uniform(-0.5, 3.0, (8, 2)), rng.uniform(-np.pi, np.pi, 8)])
    crowd_v = rng.uniform(-1.0, 1.0, (8, 2))
    one, one_v = np.array([[0.6, 0.3, np.pi]]), np.array([[-1.2, 0.0]])
    nav = ORCANavigator(BOUNDS, [], goal)
    for k in range(6):  # the crowd thins out tick by tick, then one walker is left
        n = 8 - k
        nav.step(0.1 * k, xy, crowd[:n], humans_velocity=crowd_v[:n])
    got = nav.step(0.6, xy, one, humans_velocity=one_v)
    fresh = ORCANavigator(BOUNDS, [], goal)
    fresh.step(0.5, xy, np.zeros((0, 3)))
    want = fresh.step(0.6, xy, one, humans_velocity=one_v)
    assert np.all(np.isfinite(got))
    np.testing.assert_array_equal(got, want)
    assert np.linalg.norm(want - [V_MAX, 0.0]) > 0.1  # the walker in the way changed it


def test_orca_reaches_a_goal_beside_a_wall():
    # the goal lies 0.5 m from a long wall, the robot drives straight at it: reached within
    # 4 s (3.5 m at 2 m/s takes 1.75 s). With RVO2's 5 s obstacle horizon ORCA would hold its
    # speed under d / 5 s and stop 1.4 m short.
    wall = Polygon([(-5.0, 1.0), (5.0, 1.0), (5.0, 1.5), (-5.0, 1.5)])
    nav = ORCANavigator(BOUNDS, [wall], (0.0, 0.5))
    drive(nav, (0.0, -3.0), ticks=40)
    assert nav.reached


def test_social_force_stops_where_the_wall_balances_the_drive():
    # hand-worked: at rest the drive v0 / tau = 4 m/s^2 meets the wall's U0/R exp(-(d - r)/R)
    # at d = r + R ln(U0 / (R v0 / tau)) = 0.2 + 0.2 ln(12.5) = 0.705 m from the wall; a goal
    # closer than that by more than the 0.2 m tolerance is never reached
    wall = Polygon([(-5.0, 1.0), (5.0, 1.0), (5.0, 1.5), (-5.0, 1.5)])
    nav = SocialForceNavigator(BOUNDS, [wall], (0.0, 0.8))  # the robot touching the wall
    path, _, _ = drive(nav, (0.0, -3.0), ticks=150)
    assert not nav.reached
    # after 15 s the damped approach has settled: within 1e-7 m of the balance
    assert 1.0 - path[-1, 1] == pytest.approx(0.2 + 0.2 * np.log(12.5), abs=1e-5)


def test_bad_input():
    nav = SocialForceNavigator(BOUNDS, [], (4.0, 0.0))
    with pytest.raises(ValueError, match="humans_xytheta must be a finite"):
        nav.step(0.0, (0.0, 0.0), np.array([[np.nan, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="robot_xy must be two finite numbers"):
        nav.step(0.0, (0.0, np.inf), np.zeros((0, 3)))
    nav.step(1.0, (0.0, 0.0), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="t must not go backwards"):
        nav.step(0.5, (0.0, 0.0), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="humans_velocity must be"):
        nav.step(1.1, (0.0, 0.0), np.zeros((1, 3)), humans_velocity=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="goal must be two finite numbers"):
        nav.set_goal((np.nan, 0))


def test_pyrvo_imports_without_ir_sim():
    # pyrvo declares ir-sim as a dependency; its compiled module never imports it
    code = "import sys, pyrvo; pyrvo.RVOSimulator(); print('irsim' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
