"""Known answers of the walking model: curvature, speed profile, smooth noise."""

from __future__ import annotations

import math

import numpy as np

from viden.demos.walking import SmoothNoise, arc_length, curvature, path_speed_limits, point_at, speed_profile


def test_curvature_of_a_circle_and_a_line():
    a = np.linspace(0, math.pi, 400)
    circle = 2.0 * np.stack([np.cos(a), np.sin(a)], 1)
    k = curvature(circle)
    assert np.allclose(k[50:-50], 0.5, rtol=1e-3)
    line = np.stack([np.linspace(0, 5, 50), np.zeros(50)], 1)
    assert np.allclose(curvature(line), 0.0)


def test_turn_speed_limit():
    a = np.linspace(0, math.pi, 400)
    circle = 2.0 * np.stack([np.cos(a), np.sin(a)], 1)
    v = path_speed_limits(circle, cruise=1.2, lateral_accel=0.4)
    assert np.allclose(v[50:-50], math.sqrt(0.4 / 0.5), rtol=1e-3)  # v = sqrt(a_lat R)
    assert v.max() <= 1.2


def test_speed_profile_triangle_and_trapezoid():
    s = np.linspace(0.0, 2.0, 2001)
    # a short straight: accelerate at 0.5 then decelerate at 0.5, peak sqrt(a L) = 1 m/s at the middle
    v = speed_profile(s, np.full_like(s, 5.0), v_start=0.0, accel=0.5, decel=0.5)
    assert v[0] == 0.0 and v[-1] == 0.0
    assert math.isclose(v.max(), 1.0, rel_tol=1e-3) and abs(s[v.argmax()] - 1.0) < 1e-3
    # a long one: cruise reached after v^2 / (2 a) = 0.81 m
    s = np.linspace(0.0, 10.0, 10001)
    v = speed_profile(s, np.full_like(s, 0.9), v_start=0.0, accel=0.5, decel=1.0)
    assert math.isclose(float(np.interp(0.81, s, v)), 0.9, rel_tol=1e-3)
    assert np.all(v[(s > 0.82) & (s < 10 - 0.41)] == 0.9)  # decelerates over 0.81 / 2 m


def test_point_at_interpolates_and_clamps():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    s = arc_length(path)
    assert np.allclose(s, [0, 1, 3])
    assert np.allclose(point_at(path, s, 2.0), [1.0, 1.0])
    assert np.allclose(point_at(path, s, 9.0), [1.0, 2.0])


def test_smooth_noise_stationary_std_and_correlation():
    rng = np.random.default_rng(0)
    n = SmoothNoise(std=0.5, tau=1.0, dt=0.1, rng=rng)
    x = np.array([n.step() for _ in range(20000)])
    assert abs(x.std() - 0.5) < 0.05
    lag = 10  # one tau: correlation exp(-1)
    assert abs(np.corrcoef(x[:-lag], x[lag:])[0, 1] - math.exp(-1)) < 0.05
