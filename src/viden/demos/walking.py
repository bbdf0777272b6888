"""How a person walks with a hand-held camera: speed along a path, smooth hand jitter, odometry drift.

The pieces here are free of the simulator so that they can be tested with known answers:

- :func:`path_speed_limits` / :func:`speed_profile`: the speed a person walks at along a planned path —
  a per-demo cruise speed, slower in turns (lateral acceleration limit on the path's curvature), bounded
  acceleration and deceleration, coming to rest at the path's end.
- :class:`SmoothNoise`: an Ornstein-Uhlenbeck process, the slow wobble of a hand (yaw, height).

Odometry drift is the simulator's (``viden.sim.robots.Odometry``), with visual-inertial-like parameters.
"""

from __future__ import annotations

import math

import numpy as np

from viden.geometry import wrap_angle


def arc_length(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length of a polyline.

    Args:
        path: (N, 2) points.

    Returns:
        (N,) metres, starting at 0.
    """
    path = np.asarray(path, dtype=np.float64)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def curvature(path: np.ndarray, window_m: float = 0.3) -> np.ndarray:
    """Unsigned curvature (1/m) at each point of a polyline: heading change over +-``window_m`` of arc.

    Measuring over a window of arc rather than between neighbours makes the estimate independent of how
    densely the path is sampled (a planner's raster steps give noisy per-vertex turns).

    Args:
        path: (N, 2) points.

    Returns:
        (N,) curvature, 0 at the ends and on straight parts.
    """
    path = np.asarray(path, dtype=np.float64)
    n = len(path)
    if n < 3:
        return np.zeros(n)
    s = arc_length(path)
    i0 = np.clip(np.searchsorted(s, s - window_m, side="left"), 0, n - 1)
    i1 = np.clip(np.searchsorted(s, s + window_m, side="right") - 1, 0, n - 1)
    idx = np.arange(n)
    a, b = np.minimum(i0, idx), np.maximum(i1, idx)
    back, fwd = path[idx] - path[a], path[b] - path[idx]
    h_back = np.arctan2(back[:, 1], back[:, 0])
    h_fwd = np.arctan2(fwd[:, 1], fwd[:, 0])
    turn = np.abs(wrap_angle(h_fwd - h_back))
    span = (s[b] - s[a]) / 2  # the two chords' headings are those at the middles of the halves
    ok = (np.linalg.norm(back, axis=1) > 1e-9) & (np.linalg.norm(fwd, axis=1) > 1e-9) & (span > 1e-9)
    return np.where(ok, turn / np.maximum(span, 1e-9), 0.0)


def path_speed_limits(path: np.ndarray, cruise: float, lateral_accel: float, min_speed: float = 0.25) -> np.ndarray:
    """The highest comfortable speed at each path point: ``min(cruise, sqrt(a_lat / kappa))``, at least ``min_speed``.

    Args:
        path: (N, 2) points.
        cruise: the walker's cruise speed (m/s).
        lateral_accel: lateral acceleration a person accepts in a turn (m/s^2).
        min_speed: the slowest a person still walks through the sharpest turn (m/s).

    Returns:
        (N,) m/s.
    """
    k = curvature(path)
    with np.errstate(divide="ignore"):
        v_turn = np.sqrt(lateral_accel / np.maximum(k, 1e-9))
    return np.clip(v_turn, min(min_speed, cruise), cruise)


def speed_profile(
    s: np.ndarray, v_limit: np.ndarray, v_start: float, accel: float, decel: float, v_end: float = 0.0
) -> np.ndarray:
    """A speed profile along arc length that respects point limits, acceleration and deceleration.

    Classic forward-backward pass: forward, ``v_i^2 <= v_{i-1}^2 + 2 a ds``; backward,
    ``v_i^2 <= v_{i+1}^2 + 2 d ds``; the walker starts at ``v_start`` and ends at ``v_end``.

    Args:
        s: (N,) increasing arc length (m).
        v_limit: (N,) speed limits (m/s).
        v_start: speed at s[0].
        accel: acceleration limit (m/s^2).
        decel: deceleration limit (m/s^2).
        v_end: speed at s[-1].

    Returns:
        (N,) m/s.
    """
    v = np.asarray(v_limit, dtype=np.float64).copy()
    v[0] = min(v[0], v_start)
    v[-1] = min(v[-1], v_end)
    ds = np.diff(s)
    for i in range(1, len(v)):
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2.0 * accel * ds[i - 1]))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2.0 * decel * ds[i]))
    return v


def point_at(path: np.ndarray, s_path: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length ``s`` (clamped to the path) of a polyline with cumulative length ``s_path``."""
    s = float(np.clip(s, 0.0, s_path[-1]))
    return np.array([np.interp(s, s_path, path[:, 0]), np.interp(s, s_path, path[:, 1])])


class SmoothNoise:
    """An Ornstein-Uhlenbeck process: stationary standard deviation ``std``, correlation time ``tau``.

    ``x_{k+1} = a x_k + std sqrt(1 - a^2) n_k`` with ``a = exp(-dt / tau)``, started from its stationary law.
    """

    def __init__(self, std: float, tau: float, dt: float, rng: np.random.Generator) -> None:
        self.std, self.rng = float(std), rng
        self.a = math.exp(-dt / tau)
        self.value = float(rng.normal(0.0, std)) if std > 0 else 0.0

    def step(self) -> float:
        """Advances one step of ``dt`` and returns the new value."""
        if self.std > 0:
            self.value = self.a * self.value + self.std * math.sqrt(1.0 - self.a**2) * float(self.rng.normal())
        return self.value
