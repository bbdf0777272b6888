"""SE(2) maths shared by every part of viden, for numpy arrays and torch tensors alike.

Conventions (REP-103): x forward, y left, yaw counter-clockwise, metres and radians.
A pose is ``(x, y, yaw)`` in the last axis; every function broadcasts over leading axes.
The same function accepts numpy arrays or torch tensors and returns the same kind.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

try:  # torch is a hard dependency of the project, but geometry stays importable without it.
    import torch
except ImportError:  # pragma: no cover
    torch = None  # type: ignore[assignment]

Array = Any  # np.ndarray | torch.Tensor


def _xp(x: Array):
    """The array module (numpy or torch) that ``x`` belongs to."""
    if torch is not None and isinstance(x, torch.Tensor):
        return torch
    return np


def _stack(xp, parts: list[Array]) -> Array:
    return xp.stack(parts, -1) if xp is torch else np.stack(parts, axis=-1)


def wrap_angle(a: Array) -> Array:
    """Wraps angles to [-pi, pi)."""
    xp = _xp(a)
    return xp.remainder(a + math.pi, 2 * math.pi) - math.pi


def se2_compose(a: Array, b: Array) -> Array:
    """Composes poses: ``a ∘ b``, i.e. pose ``b`` given in frame ``a`` expressed in a's parent frame.

    Args:
        a: (..., 3) poses.
        b: (..., 3) poses, relative to ``a``.

    Returns:
        (..., 3) poses.
    """
    xp = _xp(a)
    c, s = xp.cos(a[..., 2]), xp.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return _stack(xp, [x, y, wrap_angle(a[..., 2] + b[..., 2])])


def se2_inverse(a: Array) -> Array:
    """Inverts poses: ``se2_compose(a, se2_inverse(a))`` is the identity. (..., 3) -> (..., 3)."""
    xp = _xp(a)
    c, s = xp.cos(a[..., 2]), xp.sin(a[..., 2])
    x = -c * a[..., 0] - s * a[..., 1]
    y = s * a[..., 0] - c * a[..., 1]
    return _stack(xp, [x, y, wrap_angle(-a[..., 2])])


def se2_relative(ref: Array, poses: Array) -> Array:
    """Expresses ``poses`` (given in the world) in the frame of ``ref``: ``ref⁻¹ ∘ poses``.

    Args:
        ref: (..., 3) reference pose(s); broadcast against ``poses``.
        poses: (..., 3) poses in the same parent frame as ``ref``.
    """
    return se2_compose(se2_inverse(ref), poses)


def to_body(pose: Array, points: Array) -> Array:
    """Transforms world points into the body frame of ``pose``.

    Args:
        pose: (..., 3) pose of the body in the world.
        points: (..., 2) points in the world; broadcast against ``pose[..., None, :2]`` is up to the caller.

    Returns:
        (..., 2) points in the body frame (x forward, y left).
    """
    xp = _xp(pose)
    c, s = xp.cos(pose[..., 2]), xp.sin(pose[..., 2])
    dx, dy = points[..., 0] - pose[..., 0], points[..., 1] - pose[..., 1]
    return _stack(xp, [c * dx + s * dy, -s * dx + c * dy])


def to_world(pose: Array, points: Array) -> Array:
    """Transforms body-frame points of ``pose`` into the world; the inverse of :func:`to_body`."""
    xp = _xp(pose)
    c, s = xp.cos(pose[..., 2]), xp.sin(pose[..., 2])
    px, py = points[..., 0], points[..., 1]
    return _stack(xp, [pose[..., 0] + c * px - s * py, pose[..., 1] + s * px + c * py])


def place_goal(direction: Array, max_dist: float) -> Array:
    """The intermediate goal of ViDEN: the point at distance ``min(max_dist, |direction|)`` along ``direction``.

    This is the single definition shared by training (``direction`` = the target at a future time t*,
    in the body frame at t) and deployment (``direction`` = the detected target s_t), paper section II-F.

    Args:
        direction: (..., 2) body-frame point(s).
        max_dist: lambda, in metres (paper: 2.5 m).

    Returns:
        (..., 2) points; the origin stays the origin.
    """
    if torch is not None and isinstance(direction, torch.Tensor):
        norm = direction.norm(dim=-1, keepdim=True)
        return direction * torch.clamp(max_dist / norm.clamp_min(1e-9), max=1.0)
    norm = np.linalg.norm(direction, axis=-1, keepdims=True)
    return direction * np.minimum(1.0, max_dist / np.maximum(norm, 1e-9))
