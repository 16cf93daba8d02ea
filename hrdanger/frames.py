"""World frame <-> human frame (method §1)."""

from __future__ import annotations

import jax.numpy as jnp

from hrdanger.validation import check_finite, check_last_dim


def to_human_frame(points, poses):
    """Express world points in the frame of humans at ``poses``.

    ``q_ln = cos(theta) (x - x_h) + sin(theta) (y - y_h)``,
    ``q_lt = -sin(theta) (x - x_h) + cos(theta) (y - y_h)`` (method §1).

    Args:
      points: ``(..., 2)`` world positions ``(x, y)``.
      poses: ``(..., 3)`` human poses ``(x_h, y_h, theta_h)``; broadcasts against ``points``.

    Returns:
      ``(..., 2)`` positions ``(q_ln, q_lt)``: longitudinal along the walking direction,
      lateral to the human's left.
    """
    check_last_dim("points", points, 2)
    check_last_dim("poses", poses, 3)
    check_finite("points", points)
    check_finite("poses", poses)
    points = jnp.asarray(points)
    poses = jnp.asarray(poses)
    dx = points[..., 0] - poses[..., 0]
    dy = points[..., 1] - poses[..., 1]
    c, s = jnp.cos(poses[..., 2]), jnp.sin(poses[..., 2])
    return jnp.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def from_human_frame(q, poses):
    """Inverse of :func:`to_human_frame`: ``(..., 2)`` human-frame points to world."""
    check_last_dim("q", q, 2)
    check_last_dim("poses", poses, 3)
    q = jnp.asarray(q)
    poses = jnp.asarray(poses)
    c, s = jnp.cos(poses[..., 2]), jnp.sin(poses[..., 2])
    x = poses[..., 0] + c * q[..., 0] - s * q[..., 1]
    y = poses[..., 1] + s * q[..., 0] + c * q[..., 1]
    return jnp.stack([x, y], axis=-1)
