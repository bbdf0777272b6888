"""Safety of the runner's commands: input checks that stop, and the robot's limits.

A check returns a reason (a short message for people and logs) or None; the runner turns a reason into
an explicit stop. Checks take whatever a caller passes (strings, integers, objects) and never raise.
Limits are enforced on every output, whatever the network says: trajectory steps are never longer than
beta (the robot's largest motion per frame), the heading never turns faster than the robot's yaw rate, a
non-holonomic robot's trajectory never steps sideways, and velocity commands never exceed its maximum
speeds (a non-holonomic robot gets no sideways velocity).
"""

from __future__ import annotations

import math

import numpy as np

from viden.geometry import wrap_angle

MOVING = 1e-3  # metres per step below which a trajectory stands (its heading is then the planned yaw)
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def check_stamp(stamp, last_stamp: float | None, now: float | None, max_age: float) -> str | None:
    """Reason to stop for a frame stamp, or None.

    Args:
        stamp: the frame's stamp (s); anything that is not a real number is a reason.
        last_stamp: the previous accepted frame's stamp, or None.
        now: the current time on the same clock (s), or None to skip the staleness and future checks; anything
            else that is not a finite number (a clock giving NaN, a string) is a reason.
        max_age: largest accepted ``now - stamp``, and ``stamp - now`` (s).
    """
    try:
        stamp = float(stamp)
    except (TypeError, ValueError, OverflowError):
        return f"stamp must be a number of seconds, got {_short(stamp)}"
    if not math.isfinite(stamp):
        return f"non-finite stamp {stamp}"
    if now is not None:  # a clock that gives no number must not turn the staleness check off
        try:
            now = float(now)
        except (TypeError, ValueError, OverflowError):
            return f"now must be a number of seconds, got {_short(now)}"
        if not math.isfinite(now):
            return f"non-finite now {now} (the clock): the frame's age is unknown"
    if now is not None and now - stamp > max_age:
        return f"stale frame: {now - stamp:.3f} s old (limit {max_age:.3f} s)"
    if now is not None and stamp - now > max_age:
        return f"frame from the future: {stamp - now:.3f} s after now (limit {max_age:.3f} s)"
    if last_stamp is not None and stamp <= last_stamp:
        return f"frame stamp {stamp:.3f} not after the previous frame's {last_stamp:.3f}"
    return None


def _short(value) -> str:
    """``repr(value)``, cut to 60 characters (a reason is one short line)."""
    try:
        text = repr(value)
    except Exception:  # a repr that raises: the type is enough
        text = f"<{type(value).__name__}>"
    return text if len(text) <= 60 else text[:57] + "..."


def _real_array(name: str, value) -> tuple[np.ndarray | None, str | None]:
    """``value`` as a numeric array (no copy when it is one), or the reason it is not one."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError) as e:
        return None, f"{name} is not an array ({e})"
    if a.dtype.kind not in "iuf":
        return None, f"{name} must hold real numbers, got dtype {a.dtype}"
    return a, None


def check_inputs(depth, target=None, box=None, odom=None, rgb_size=None) -> str | None:
    """Reason to stop for malformed or non-finite inputs, or None.

    Args:
        depth: (H, W) float metres; 0 = invalid pixel, NaN / inf are refused (convert them to 0 upstream),
            and so is integer depth (millimetres: convert to metres upstream).
        target: (2,) or None.  box: (4,) or None.  odom: (3,) or None.
        rgb_size: (W, H) positive integers of the image ``box`` refers to, or None.
    """
    d, reason = _real_array("depth", depth)
    if reason:
        return reason
    if d.dtype.kind != "f":
        return f"depth has dtype {d.dtype}, expected float metres (integer millimetres: divide by 1000)"
    if d.ndim != 2 or min(d.shape) < 1:
        return f"depth must be a 2-D (H, W) image, got shape {d.shape}"
    finite = np.isfinite(d) & (np.abs(d) <= _FLOAT32_MAX)
    if not finite.all():
        return f"non-finite depth ({int((~finite).sum())} pixels)"
    if (d < 0).any():
        return "negative depth"
    for name, value, size in (("target", target, 2), ("box", box, 4), ("odom", odom, 3)):
        if value is None:
            continue
        a, reason = _real_array(name, value)
        if reason:
            return reason
        if a.size != size:
            return f"{name} must have shape ({size},), got {a.shape}"
        a = a.astype(np.float64).reshape(-1)
        if not (np.isfinite(a) & (np.abs(a) <= _FLOAT32_MAX)).all():
            return f"non-finite {name} {a.tolist()}"
    if rgb_size is not None:
        size, reason = _real_array("rgb_size", rgb_size)
        if reason or size.shape != (2,) or not (np.isfinite(size) & (size >= 1) & (size <= 1e5)).all():
            return reason or f"rgb_size must be (W, H) in pixels, got {rgb_size!r}"
    return None


def check_outputs(*arrays: np.ndarray) -> str | None:
    """Reason to stop when the network's outputs are not finite, or None."""
    for a in arrays:
        if not np.isfinite(a).all():
            return "non-finite policy output"
    return None


def clip_steps(waypoints: np.ndarray, beta: float, max_turn: float | None = None, holonomic: bool = True) -> np.ndarray:
    """A trajectory within a robot's limits, rebuilt step by step from the origin.

    - Every step is at most ``beta`` metres long; a holonomic robot's keeps its direction.
    - The heading turns by at most ``max_turn`` rad per step (None = no limit) towards the planned heading:
      the planned yaw for a holonomic robot. For a non-holonomic robot (a unicycle) it is the heading the
      plan's own steps imply (a step is the chord of an arc, whose direction is the mean of the headings
      before and after it), or the planned yaw while the plan stands (steps under :data:`MOVING`).
    - A non-holonomic robot moves only along its heading: each step is the chord of an arc that turns by
      the step's turn and is at most ``beta`` long, never backwards or sideways; its yaw column is that
      heading.

    A plan already within the limits comes back unchanged (a unicycle's arcs too).

    Args:
        waypoints: (h, 3) (x, y, yaw) poses from the origin, one per frame.
        beta: largest step length (m).
        max_turn: largest heading change per step (rad): the yaw rate limit times the frame period.
        holonomic: the robot can move sideways.

    Returns:
        (h, 3) float32.
    """

    def wrap(angle: float) -> float:
        return float(wrap_angle(angle))

    wp = np.asarray(waypoints, dtype=np.float64)
    out = np.empty_like(wp)
    x = y = yaw = 0.0  # the limited trajectory so far
    px = py = 0.0  # the plan's previous position: planned steps are differences of the plan
    planned, last_dir = 0.0, None  # the plan's heading before the step (the robot's at the start)
    for k, (wx, wy, wyaw) in enumerate(wp.tolist()):
        dx, dy = wx - px, wy - py
        px, py = wx, wy
        length = math.hypot(dx, dy)
        if holonomic or length <= MOVING:
            planned, last_dir = wyaw, None
        else:
            direction = math.atan2(dy, dx)
            # the heading after the arc: the chord's direction plus half the arc's turn, which is the turn from
            # the known heading before it (first step), else half the change of direction of the chords
            bend = wrap(direction - planned) if last_dir is None else 0.5 * wrap(direction - last_dir)
            planned, last_dir = direction + bend, direction
        turn = wrap(planned - yaw)
        if max_turn is not None:
            turn = min(max(turn, -max_turn), max_turn)
        if holonomic:
            scale = min(1.0, beta / max(length, 1e-12))
            x, y = x + dx * scale, y + dy * scale
        else:
            mid, half = yaw + 0.5 * turn, 0.5 * abs(turn)
            chord = beta * (math.sin(half) / half if half > 1e-9 else 1.0)  # the arc is at most beta long
            forward = min(max(dx * math.cos(mid) + dy * math.sin(mid), 0.0), chord)
            x, y = x + forward * math.cos(mid), y + forward * math.sin(mid)
        yaw += turn
        out[k] = (x, y, wrap(yaw))
    return out.astype(np.float32)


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
