"""The social force model against PySocialForce (MIT, the oracle) and hand-worked cases.

PySocialForce's ``SocialForce`` is Moussaid et al. 2009 in closed form (here with the published
``A = 4.5`` as its factor), its ``DesiredForce`` the driving term (with its speed multiplier set to
1, the desired speed is the current one) and its ``SpaceRepulsiveForce`` Helbing & Molnar's
obstacle potential, differentiated by forward differences with a step ``h`` = 1e-3 m: the error of
such a difference is at most ``h/2`` times the potential's second derivative, whose eigenvalues are
``|f|/R`` (radial) and ``|f|/d`` (tangential) for an obstacle at distance ``d``, so the obstacle
terms are compared within ``sum_B h/2 |f_B| (1/R + 1/d_B)`` (plus the next order, ``h/R`` of it).
Everything runs in float64.
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from planner import socialforce as sf


@contextlib.contextmanager
def _quiet_import():
    """Undo what importing PySocialForce does to the process.

    Its ``utils.logging`` sets the root logger to DEBUG and hangs a stream handler and a
    ``FileHandler("file.log")`` (opened in the working directory) on it, so every later warning
    of the test process (Dask's included) would land in a ``file.log`` beside the sources. The
    import runs in a temporary folder and the root logger gets its handlers and level back.
    """
    root = logging.getLogger()
    handlers, level, cwd = list(root.handlers), root.level, os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            yield
        finally:
            os.chdir(cwd)
            for h in [h for h in root.handlers if h not in handlers]:
                root.removeHandler(h)
                h.close()
            root.setLevel(level)


with _quiet_import():
    pysocialforce = pytest.importorskip("pysocialforce")
    from pysocialforce import forces as psf_forces
    from pysocialforce.utils import config as psf_config

P = sf.MOUSSAID_2009


@pytest.fixture(scope="module", autouse=True)
def float64():
    with jax.enable_x64(True):
        yield


def _psf_config(tmp_path):
    toml = tmp_path / "sf.toml"
    toml.write_text(
        "[scene]\nenable_group = false\nagent_radius = 0.0\nstep_width = 0.1\n"
        "max_speed_multiplier = 1.0\ntau = 0.5\nresolution = 10\n"
        "[desired_force]\nfactor = 1.0\nrelaxation_time = 0.5\ngoal_threshold = 0.0\n"
        f"[social_force]\nfactor = {P.A}\nlambda_importance = {P.lam}\ngamma = {P.gamma}\n"
        f"n = {P.n}\nn_prime = {P.n_prime}\n"
        f"[space_repulsive_force]\nfactor = 1.0\nu0 = {P.u0}\nr = {P.r}\n"
    )
    cfg = psf_config.DefaultConfig()
    cfg.load_config(str(toml))
    return cfg


def _psf(state, cfg, obstacles=None):
    """PySocialForce's three forces on ``state`` rows ``(x, y, vx, vy, gx, gy)``."""
    sim = pysocialforce.Simulator(state.copy(), obstacles=None)
    sim.config = cfg
    sim.scene_config = cfg.sub_config("scene")
    sim.peds = pysocialforce.scene.PedState(state.copy(), None, sim.scene_config)
    if obstacles is not None:
        sim.env._obstacles = [np.asarray(o, dtype=float).reshape(-1, 2) for o in obstacles]
    out = {}
    for name, cls in (
        ("desired", psf_forces.DesiredForce),
        ("social", psf_forces.SocialForce),
        ("space", psf_forces.SpaceRepulsiveForce),
    ):
        f = cls()
        f.init(sim, cfg)
        out[name] = np.asarray(f.get_force())
    return out


def _ours(state, obstacles=None, extra=None):
    x, v, g = state[:, 0:2], state[:, 2:4], state[:, 4:6]
    n = len(x)
    obs = sf.obstacle_arrays((), None if obstacles is None else obstacles)
    ex = np.zeros((0, 2)) if extra is None else extra[:, :2]
    ev = np.zeros((0, 2)) if extra is None else extra[:, 2:4]
    a = sf.accelerations(
        jnp.asarray(x),
        jnp.asarray(v),
        jnp.asarray(g),
        jnp.asarray(np.linalg.norm(v, axis=1)),
        jnp.zeros(n),
        jnp.ones(n, bool),
        jnp.asarray(ex),
        jnp.asarray(ev),
        jnp.ones(len(ex), bool),
        obs,
        P,
    )
    return np.asarray(a)


def _no_wrap(state) -> bool:
    """PySocialForce takes theta as a plain difference of angles; the model's theta is wrapped
    to (-pi, pi]. The two agree where no pair's difference leaves that interval."""
    x, v = state[:, :2], state[:, 2:4]
    n = len(x)
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            e = (x[i] - x[j]) / np.linalg.norm(x[i] - x[j])
            d = P.lam * (v[j] - v[i]) + e
            diff = np.arctan2(d[1], d[0]) - np.arctan2(e[1], e[0])
            if abs(diff) > np.pi:
                return False
    return True


def _random_states(rng, n_people, count):
    out = []
    while len(out) < count:
        x = rng.uniform(-3, 3, (n_people, 2))
        heading = rng.uniform(-np.pi, np.pi, n_people)
        speed = rng.uniform(0.3, 1.8, n_people)
        v = np.stack([np.cos(heading), np.sin(heading)], 1) * speed[:, None]
        g = x + rng.uniform(-8, 8, (n_people, 2))
        state = np.concatenate([x, v, g], axis=1)
        if _no_wrap(state):
            out.append(state)
    return out


def test_interaction_and_driving_match_pysocialforce(tmp_path):
    cfg = _psf_config(tmp_path)
    rng = np.random.default_rng(7)
    for state in _random_states(rng, 6, 20):
        ref = _psf(state, cfg)
        ours = _ours(state)
        np.testing.assert_allclose(ours, ref["desired"] + ref["social"], rtol=1e-10, atol=1e-12)


def test_obstacle_force_matches_pysocialforce(tmp_path):
    cfg = _psf_config(tmp_path)
    rng = np.random.default_rng(8)
    for _ in range(20):
        state = _random_states(rng, 1, 1)[0]
        pts = state[0, :2] + rng.uniform(-0.6, 0.6, (3, 2))
        ref = _psf(state, cfg, obstacles=list(pts))
        # points are circles of radius 0; the driving term is the same as above
        ours = _ours(state, obstacles=np.concatenate([pts, np.zeros((3, 1))], axis=1))
        d = np.linalg.norm(state[0, :2] - pts, axis=1)
        f = P.u0 / P.r * np.exp(-d / P.r)
        h = 1e-3
        bound = np.sum(h / 2 * f * (1 / P.r + 1 / d)) * (1 + h / P.r)
        err = np.abs(ours - ref["desired"] - ref["space"]).max()
        assert err <= bound, (err, bound)
        # and the bound is not vacuous: the forces are far larger
        assert np.sum(f) > 10 * bound


def test_polygon_nearest_point_is_exact():
    # a wall along y = 0 from x = -5 to 5 (as a thin rectangle) and a person at (0.3, 0.5):
    # the force is U0/R exp(-d/R) along +y with d = 0.5 (hand-worked)
    wall = np.array([[-5.0, -0.1], [5.0, -0.1], [5.0, 0.0], [-5.0, 0.0]])
    obs = sf.obstacle_arrays([wall])
    x = jnp.array([[0.3, 0.5]])
    a = sf.accelerations(
        x,
        jnp.zeros((1, 2)),
        x,  # at its goal: no driving
        jnp.zeros(1),
        jnp.zeros(1),
        jnp.ones(1, bool),
        jnp.zeros((0, 2)),
        jnp.zeros((0, 2)),
        jnp.zeros(0, bool),
        obs,
        P,
    )
    expect = P.u0 / P.r * np.exp(-0.5 / P.r)
    np.testing.assert_allclose(np.asarray(a), [[0.0, expect]], rtol=1e-12, atol=1e-12)


def test_evasion_is_away_from_the_side_of_the_other():
    # walking along +x at 1 m/s; someone standing 3 m ahead, 0.3 m to the left: the person
    # slows down and steps to the right (negative y); mirrored, to the left
    for side in (+1, -1):
        state = np.array([[0.0, 0.0, 1.0, 0.0, 10.0, 0.0]])
        other = np.array([[3.0, 0.3 * side, 0.0, 0.0]])
        a = _ours(state, extra=other)[0]
        assert a[0] < 0 and np.sign(a[1]) == -side


def test_head_on_has_no_lateral_force():
    # exactly head on (theta = 0) the evasion term vanishes: sign(0) = 0
    state = np.array([[0.0, 0.0, 1.0, 0.0, 10.0, 0.0]])
    a = _ours(state, extra=np.array([[3.0, 0.0, -1.0, 0.0]]))[0]
    assert a[0] < 0 and a[1] == 0.0


def test_step_is_semi_implicit_euler_with_speed_cap():
    x = jnp.array([[0.0, 0.0], [5.0, 5.0]])
    v = jnp.array([[1.0, 0.0], [0.0, 0.0]])
    goal = jnp.array([[100.0, 0.0], [5.0, 5.0]])
    v0 = jnp.array([1.5, 0.0])
    present = jnp.array([True, False])
    args = (jnp.zeros((0, 2)), jnp.zeros((0, 2)), jnp.zeros(0, bool), sf.obstacle_arrays())
    a = sf.accelerations(x, v, goal, v0, jnp.zeros(2), present, *args, P)
    xn, vn = sf.sf_step(x, v, goal, v0, 1.3 * v0, jnp.zeros(2), present, *args, P, 0.1)
    # the second row is padding: unchanged, no acceleration
    assert np.all(np.asarray(a)[1] == 0) and np.all(np.asarray(xn)[1] == [5.0, 5.0])
    # first row: the far-off padding row exerts nothing, so a = (1.5 - 1.0)/0.5 along x
    np.testing.assert_allclose(np.asarray(a)[0], [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.asarray(vn)[0], [1.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.asarray(xn)[0], [0.11, 0.0], atol=1e-12)
    # the cap: a desired speed far above vmax is cut to vmax
    xn, vn = sf.sf_step(x, v * 10, goal, v0, 1.3 * v0, jnp.zeros(2), present, *args, P, 0.1)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(vn)[0]), 1.95, rtol=1e-12)


def test_bucket_sizes():
    assert [sf.bucket(n) for n in (0, 1, 8, 9, 33, 64, 65)] == [8, 8, 8, 16, 64, 64, 128]


def test_bad_obstacles_are_refused():
    with pytest.raises(ValueError, match="polygons"):
        sf.obstacle_arrays([np.array([[0.0, np.nan], [1.0, 0.0]])])
    with pytest.raises(ValueError, match="circles"):
        sf.obstacle_arrays((), np.array([[0.0, 0.0, -1.0]]))
