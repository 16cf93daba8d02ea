"""The social force model: people (and the social-force robot) as driven particles (method §14).

Each agent ``i`` at ``x_i`` with velocity ``v_i`` heads for a goal ``g_i`` at its desired speed
``v0_i`` and is pushed away by the other agents ``j`` (people, the robot) and the static
obstacles ``B`` (Helbing & Molnar, Phys. Rev. E 51, 1995, with the pedestrian interaction of
Moussaid et al., Proc. R. Soc. B 276, 2009):

    dv_i/dt = (v0_i e_i - v_i) / tau + sum_j f_ij + sum_B f_iB,     e_i = (g_i - x_i) / |g_i - x_i|

    f_ij = -A exp(-d_ij / B_ij) [exp(-(n' B_ij theta_ij)^2) t_ij
                                 + sign(theta_ij) exp(-(n B_ij theta_ij)^2) n_ij]

with ``e_ij = (x_j - x_i) / d_ij`` the direction to ``j``, ``D_ij = lambda (v_i - v_j) + e_ij``,
``t_ij = D_ij / |D_ij|`` the interaction direction, ``n_ij`` its left normal, ``B_ij = gamma
|D_ij|`` and ``theta_ij`` the angle from ``t_ij`` to ``e_ij`` in ``(-pi, pi]`` (the deceleration
term along ``-t_ij``, the evasion term away from the side ``j`` is on); and the repulsion of an
obstacle ``B`` from its nearest point ``p_iB``, ``d_iB = |x_i - p_iB| - r_i`` (``r_i`` the body
radius the agent keeps off walls: 0 for people as in Helbing & Molnar, the robot's radius for
the robot):

    f_iB = (U0 / R) exp(-d_iB / R) (x_i - p_iB) / |x_i - p_iB|      (the gradient of U0 exp(-d/R))

Parameters (:class:`SocialForceParams`, published values, cited there): ``A = 4.5 m/s^2``,
``gamma = 0.35``, ``lambda = 2``, ``n = 2``, ``n' = 3`` (Moussaid et al. 2009, fitted on
their controlled avoidance experiments), ``tau = 0.5 s``, ``U0 = 10 m^2/s^2``, ``R = 0.2 m``
(Helbing & Molnar 1995). Integration as PySocialForce and libpedsim do it (semi-implicit
Euler): ``v <- cap(v + dt a, vmax_i)``, ``x <- x + dt v``.

:func:`accelerations` is one jitted, vmapped JAX evaluation over all agents (padded arrays with a
``present`` mask, so a changing number of people compiles once per power-of-two bucket);
:func:`sf_step` integrates one step. The reactive pedestrians of the simulation
(``planner.sim.pedestrians``) and the social-force robot (``planner.baselines``) both use them.
PySocialForce (MIT) is the test oracle of the forces (``tests/planner/test_socialforce.py``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "SocialForceParams",
    "MOUSSAID_2009",
    "ObstacleArrays",
    "obstacle_arrays",
    "accelerations",
    "sf_step",
    "bucket",
]


class SocialForceParams(NamedTuple):
    """Parameters of the social force model (module docstring); a pytree of floats.

    Attributes:
      A: strength of the interaction (m/s^2), Moussaid et al. 2009: 4.5.
      gamma: range of the interaction per unit of ``|D|``, Moussaid et al. 2009: 0.35.
      lam: weight of the relative velocity in ``D`` (s/m), Moussaid et al. 2009: 2.0.
      n: angular width of the evasion term, Moussaid et al. 2009: 2.0.
      n_prime: angular width of the deceleration term, Moussaid et al. 2009: 3.0.
      tau: relaxation time of the driving term (s), Helbing & Molnar 1995: 0.5.
      u0: obstacle potential strength (m^2/s^2), Helbing & Molnar 1995: 10.
      r: obstacle potential range (m), Helbing & Molnar 1995: 0.2.
      max_speed_factor: ``vmax_i = max_speed_factor * v0_i``, Helbing & Molnar 1995: 1.3.
    """

    A: float = 4.5
    gamma: float = 0.35
    lam: float = 2.0
    n: float = 2.0
    n_prime: float = 3.0
    tau: float = 0.5
    u0: float = 10.0
    r: float = 0.2
    max_speed_factor: float = 1.3


#: The published set used throughout (Moussaid et al. 2009; Helbing & Molnar 1995).
MOUSSAID_2009 = SocialForceParams()


class ObstacleArrays(NamedTuple):
    """Static obstacles as padded arrays for the JAX step.

    Attributes:
      edge_a, edge_b: ``(O, E, 2)`` the edges of ``O`` polygons (shorter polygons repeat their
        last edge, which changes no nearest point).
      circles: ``(C, 3)`` rows ``(x, y, radius)``.
    """

    edge_a: np.ndarray
    edge_b: np.ndarray
    circles: np.ndarray


def obstacle_arrays(polygons=(), circles=None) -> ObstacleArrays:
    """Polygons (each ``(M, 2)`` vertices, closed implicitly) and circles ``(C, 3)`` as
    :class:`ObstacleArrays`; ``ValueError`` on a malformed or non-finite input."""
    polys = [np.asarray(p, dtype=float) for p in polygons]
    for p in polys:
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2 or not np.all(np.isfinite(p)):
            raise ValueError(f"polygons must be finite (M>=2, 2) arrays; got {p!r}")
    c = np.zeros((0, 3)) if circles is None else np.asarray(circles, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(c)) or np.any(c[:, 2] < 0):
        raise ValueError(f"circles must be finite rows (x, y, radius >= 0); got {c!r}")
    e_max = max([len(p) for p in polys], default=1)
    a = np.zeros((len(polys), e_max, 2))
    b = np.zeros((len(polys), e_max, 2))
    for k, p in enumerate(polys):
        q = np.roll(p, -1, axis=0)
        a[k, : len(p)], b[k, : len(p)] = p, q
        a[k, len(p) :], b[k, len(p) :] = p[-1], q[-1]
    return ObstacleArrays(a, b, c)


def bucket(n: int, minimum: int = 8) -> int:
    """The padded size for ``n`` agents: the next power of two, at least ``minimum``."""
    return max(minimum, 1 << max(0, math.ceil(math.log2(max(n, 1)))))


def _safe_unit(d: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``(d / |d|, |d|)`` with a zero vector (and zero gradient) where ``|d| = 0``."""
    sq = jnp.sum(d * d, axis=-1)
    ok = sq > 0
    norm = jnp.sqrt(jnp.where(ok, sq, 1.0))
    return jnp.where(ok[..., None], d / norm[..., None], 0.0), jnp.where(ok, norm, 0.0)


def _interaction(xi, vi, xj, vj, p: SocialForceParams) -> jnp.ndarray:
    """Moussaid's ``f_ij`` (module docstring) of the sources ``j`` ``(S, 2)`` on agent ``i``."""
    e, d = _safe_unit(xj - xi)
    big_d = p.lam * (vi - vj) + e
    t, dlen = _safe_unit(big_d)
    # theta: the angle from t to e, wrapped to (-pi, pi]
    theta = jnp.arctan2(t[:, 0] * e[:, 1] - t[:, 1] * e[:, 0], jnp.sum(t * e, axis=-1))
    b = p.gamma * dlen
    ok = (b > 0) & (d > 0)
    b = jnp.where(ok, b, 1.0)
    decel = jnp.exp(-d / b - (p.n_prime * b * theta) ** 2)
    evade = jnp.sign(theta) * jnp.exp(-d / b - (p.n * b * theta) ** 2)
    normal = jnp.stack([-t[:, 1], t[:, 0]], axis=-1)  # left of t
    f = -p.A * (decel[:, None] * t + evade[:, None] * normal)
    return jnp.where(ok[:, None], f, 0.0)


def _nearest_on_polygons(x, edge_a, edge_b) -> jnp.ndarray:
    """Nearest point ``(O, 2)`` of each polygon's boundary to ``x (2,)``."""
    ab = edge_b - edge_a  # (O, E, 2)
    den = jnp.sum(ab * ab, axis=-1)
    s = jnp.sum((x - edge_a) * ab, axis=-1) / jnp.where(den > 0, den, 1.0)
    s = jnp.clip(jnp.where(den > 0, s, 0.0), 0.0, 1.0)
    c = edge_a + s[..., None] * ab  # (O, E, 2)
    dist = jnp.sum((x - c) ** 2, axis=-1)
    k = jnp.argmin(dist, axis=-1)  # (O,)
    return jnp.take_along_axis(c, k[:, None, None], axis=1)[:, 0]


def _obstacle_force(x, radius, obs: ObstacleArrays, p: SocialForceParams) -> jnp.ndarray:
    """Helbing & Molnar's ``sum_B f_iB`` on an agent at ``x (2,)`` of body radius ``radius``."""
    out = jnp.zeros(2, dtype=x.dtype)
    if obs.edge_a.shape[0]:
        near = _nearest_on_polygons(x, obs.edge_a, obs.edge_b)
        u, dist = _safe_unit(x - near)
        mag = p.u0 / p.r * jnp.exp(-(dist - radius) / p.r)
        out = out + jnp.sum(mag[:, None] * u, axis=0)
    if obs.circles.shape[0]:
        u, dist = _safe_unit(x - obs.circles[:, :2])
        mag = p.u0 / p.r * jnp.exp(-(dist - obs.circles[:, 2] - radius) / p.r)
        out = out + jnp.sum(mag[:, None] * u, axis=0)
    return out


def _agent_accel(xi, vi, gi, v0i, ri, i, src_x, src_v, src_on, obs, p):
    e, dist = _safe_unit(gi - xi)
    drive = (v0i * e - vi) / p.tau
    f = _interaction(xi, vi, src_x, src_v, p)
    # every present source but the agent itself (sources 0..N-1 are the agents)
    use = src_on & (jnp.arange(src_x.shape[0]) != i)
    social = jnp.sum(jnp.where(use[:, None], f, 0.0), axis=0)
    return drive + social + _obstacle_force(xi, ri, obs, p)


@jax.jit
def accelerations(
    x: jnp.ndarray,
    v: jnp.ndarray,
    goal: jnp.ndarray,
    v0: jnp.ndarray,
    radius: jnp.ndarray,
    present: jnp.ndarray,
    extra_x: jnp.ndarray,
    extra_v: jnp.ndarray,
    extra_on: jnp.ndarray,
    obs: ObstacleArrays,
    params: SocialForceParams = MOUSSAID_2009,
) -> jnp.ndarray:
    """The social-force acceleration ``dv/dt`` of every agent (module docstring), ``(N, 2)``.

    Args:
      x, v, goal: ``(N, 2)`` positions, velocities, goals of the agents (padded rows allowed).
      v0: ``(N,)`` desired speeds; radius: ``(N,)`` body radii kept off the obstacles.
      present: ``(N,)`` bool, the rows that are agents (the others exert and feel nothing:
        their acceleration is 0).
      extra_x, extra_v: ``(K, 2)`` further sources of the interaction force that are not
        moved (the robot, as the people see it); extra_on: ``(K,)`` bool.
      obs: the static obstacles (:func:`obstacle_arrays`).
      params: :class:`SocialForceParams`.
    """
    src_x = jnp.concatenate([x, extra_x])
    src_v = jnp.concatenate([v, extra_v])
    src_on = jnp.concatenate([present, extra_on])
    idx = jnp.arange(x.shape[0])
    acc = jax.vmap(_agent_accel, in_axes=(0, 0, 0, 0, 0, 0, None, None, None, None, None))(
        x, v, goal, v0, radius, idx, src_x, src_v, src_on, obs, params
    )
    return jnp.where(present[:, None], acc, 0.0)


def _cap(v: jnp.ndarray, vmax: jnp.ndarray) -> jnp.ndarray:
    u, speed = _safe_unit(v)
    return u * jnp.minimum(speed, vmax)[:, None]


@jax.jit
def sf_step(
    x, v, goal, v0, vmax, radius, present, extra_x, extra_v, extra_on, obs, params, dt
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """One semi-implicit Euler step of :func:`accelerations`: ``v <- cap(v + dt a, vmax)``,
    ``x <- x + dt v``; rows not ``present`` are returned unchanged. Returns ``(x, v)``."""
    a = accelerations(x, v, goal, v0, radius, present, extra_x, extra_v, extra_on, obs, params)
    v_new = _cap(v + dt * a, vmax)
    x_new = x + dt * v_new
    on = present[:, None]
    return jnp.where(on, x_new, x), jnp.where(on, v_new, v)
