"""Safety of the runner's commands: input checks that stop, and the robot's limits.

A check returns a reason (a short message for people and logs) or None; the runner turns a reason into
an explicit stop. Limits are enforced on every output, whatever the network says: trajectory steps are
never longer than beta (the robot's largest motion per frame), velocity commands never exceed its
maximum speeds (a non-holonomic robot gets no sideways velocity).
"""

from __future__ import annotations

import math

import numpy as np


def check_stamp(stamp: float, last_stamp: float | None, now: float | None, max_age: float) -> str | None:
    """Reason to stop for a frame stamp, or None.

    Args:
        stamp: the frame's stamp (s).
        last_stamp: the previous accepted frame's stamp, or None.
        now: the current time on the same clock (s), or None to skip the staleness check.
        max_age: largest accepted ``now - stamp`` (s).
    """
    if not math.isfinite(stamp):
        return f"non-finite stamp {stamp}"
    if now is not None and now - stamp > max_age:
        return f"stale frame: {now - stamp:.3f} s old (limit {max_age:.3f} s)"
    if last_stamp is not None and stamp <= last_stamp:
        return f"frame stamp {stamp:.3f} not after the previous frame's {last_stamp:.3f}"
    return None


def check_inputs(
    depth: np.ndarray, target: np.ndarray | None, box: np.ndarray | None, odom: np.ndarray | None
) -> str | None:
    """Reason to stop for malformed or non-finite inputs, or None.

    Args:
        depth: (H, W) metres; 0 = invalid pixel, NaN / inf are refused (convert them to 0 upstream).
        target: (2,) or None.  box: (4,) or None.  odom: (3,) or None.
    """
    if depth.ndim != 2 or min(depth.shape) < 1:
        return f"depth must be a 2-D (H, W) image, got shape {depth.shape}"
    if not np.isfinite(depth).all():
        return f"non-finite depth ({int((~np.isfinite(depth)).sum())} pixels)"
    if (depth < 0).any():
        return "negative depth"
    for name, value, size in (("target", target, 2), ("box", box, 4), ("odom", odom, 3)):
        if value is None:
            continue
        if value.shape != (size,):
            return f"{name} must have shape ({size},), got {value.shape}"
        if not np.isfinite(value).all():
            return f"non-finite {name} {value.tolist()}"
    return None


def check_outputs(*arrays: np.ndarray) -> str | None:
    """Reason to stop when the network's outputs are not finite, or None."""
    for a in arrays:
        if not np.isfinite(a).all():
            return "non-finite policy output"
    return None


def clip_steps(waypoints: np.ndarray, beta: float) -> np.ndarray:
    """Shortens every step of a trajectory to at most ``beta`` metres, keeping its direction and yaw.

    Args:
        waypoints: (h, 3) (x, y, yaw) poses from the origin, one per frame.
        beta: largest step length (m).

    Returns:
        (h, 3) float32, re-accumulated from the clipped steps.
    """
    wp = np.asarray(waypoints, dtype=np.float64)
    xy = wp[:, :2]
    steps = np.diff(np.concatenate([np.zeros((1, 2)), xy]), axis=0)  # (h, 2)
    length = np.linalg.norm(steps, axis=-1, keepdims=True)
    steps = steps * np.minimum(1.0, beta / np.maximum(length, 1e-12))
    return np.concatenate([np.cumsum(steps, axis=0), wp[:, 2:3]], axis=-1).astype(np.float32)


def clip_twist(cmd: np.ndarray, max_lin: float, max_ang: float, holonomic: bool) -> np.ndarray:
    """(3,) (vx, vy, wz) command within the robot's limits: |(vx, vy)| <= max_lin, |wz| <= max_ang.

    Non-finite commands become zero; a non-holonomic robot gets vy = 0.
    """
    cmd = np.asarray(cmd, dtype=np.float64).copy()
    if not np.isfinite(cmd).all():
        return np.zeros(3)
    if not holonomic:
        cmd[1] = 0.0
    speed = float(np.hypot(cmd[0], cmd[1]))
    if speed > max_lin:
        cmd[:2] *= max_lin / speed
    cmd[2] = float(np.clip(cmd[2], -max_ang, max_ang))
    return cmd
