"""Stops and limits of the runner's commands."""

from __future__ import annotations

import numpy as np
import pytest

from viden.deploy.safety import check_inputs, check_outputs, check_stamp, clip_steps, clip_twist


def test_stamp_checks():
    assert check_stamp(1.0, 0.9, 1.05, 0.5) is None
    assert "stale" in check_stamp(1.0, 0.9, 1.6, 0.5)
    assert "not after" in check_stamp(0.9, 0.9, None, 0.5)
    assert "non-finite" in check_stamp(float("nan"), None, None, 0.5)


def test_input_checks():
    depth = np.ones((4, 4), np.float32)
    assert check_inputs(depth, None, None, None) is None
    bad = depth.copy()
    bad[1, 1] = np.nan
    assert "non-finite depth" in check_inputs(bad, None, None, None)
    assert "negative" in check_inputs(-depth, None, None, None)
    assert "target" in check_inputs(depth, np.array([np.inf, 0.0]), None, None)
    assert "odom" in check_inputs(depth, None, None, np.zeros(2))
    assert "2-D" in check_inputs(depth[None], None, None, None)
    assert check_outputs(np.zeros(3), np.array([np.nan])) is not None


def test_clip_steps_limits_every_step_to_beta():
    wp = np.array([[0.05, 0.0, 0.1], [0.35, 0.4, 0.2], [0.35, 0.4, 0.3]])  # steps 0.05, 0.5, 0
    out = clip_steps(wp, 0.1)
    steps = np.linalg.norm(np.diff(np.concatenate([np.zeros((1, 2)), out[:, :2]]), axis=0), axis=-1)
    np.testing.assert_allclose(steps, [0.05, 0.1, 0.0], atol=1e-6)
    np.testing.assert_allclose(out[1, :2], [0.05 + 0.06, 0.08], atol=1e-6)  # direction (0.6, 0.8) kept
    np.testing.assert_allclose(out[:, 2], wp[:, 2], atol=1e-6)


def test_clip_twist():
    np.testing.assert_allclose(clip_twist([3.0, 4.0, -9.0], 1.0, 1.5, True), [0.6, 0.8, -1.5])
    np.testing.assert_allclose(clip_twist([3.0, 4.0, 0.5], 1.0, 1.5, False), [1.0, 0.0, 0.5])
    np.testing.assert_allclose(clip_twist([np.nan, 0.0, 0.0], 1.0, 1.5, True), [0.0, 0.0, 0.0])


def _steps(full):
    """Per-step (dx, dy), heading change and mean heading of a (h, 3) plan from the origin."""
    poses = np.vstack([np.zeros(3), np.asarray(full, np.float64)])
    d = np.diff(poses[:, :2], axis=0)
    dyaw = (np.diff(poses[:, 2]) + np.pi) % (2 * np.pi) - np.pi
    return d, dyaw, poses[:-1, 2] + dyaw / 2


def test_clip_steps_limits_the_heading_rate_towards_the_planned_yaw():
    wp = np.array([[0.05, 0.0, 3.0], [0.1, 0.0, 3.0], [0.15, 0.0, -3.0]])  # +3 rad, then across the +-pi seam
    out = clip_steps(wp, 0.1, max_turn=0.15)
    np.testing.assert_allclose(out[:, 2], [0.15, 0.30, 0.45], atol=1e-6)  # still turning left, 0.15 per step
    np.testing.assert_allclose(out[:, :2], wp[:, :2], atol=1e-6)  # a holonomic robot's positions are kept
    _, dyaw, _ = _steps(clip_steps(np.array([[0.0, 0.0, 3.0]] * 30), 0.1, max_turn=0.15))
    assert np.abs(dyaw).max() <= 0.15 + 1e-6 and dyaw.sum() == pytest.approx(3.0, abs=1e-5)  # and gets there


def test_clip_steps_keeps_a_valid_plan():
    rng = np.random.default_rng(0)
    yaw = np.cumsum(rng.uniform(-0.1, 0.1, 32))
    xy = np.cumsum(rng.uniform(-0.06, 0.06, (32, 2)), axis=0)
    wp = np.column_stack([xy, (yaw + np.pi) % (2 * np.pi) - np.pi])
    np.testing.assert_allclose(clip_steps(wp, 0.1, 0.15, holonomic=True), wp, atol=1e-6)
    # a unicycle's arc (0.08 m per step turning 0.1 rad per step) is within a TurtleBot-like robot's limits
    heading = 0.1 * np.arange(1, 33)
    mid = heading - 0.05
    chord = 0.08 * np.sin(0.05) / 0.05
    arc = np.cumsum([chord * np.cos(mid), chord * np.sin(mid)], axis=1).T
    out = clip_steps(np.column_stack([arc, np.zeros(32)]), 0.1, 0.284, holonomic=False)  # the network's yaw: 0
    np.testing.assert_allclose(out[:, :2], arc, atol=1e-5)
    np.testing.assert_allclose(out[:, 2], (heading + np.pi) % (2 * np.pi) - np.pi, atol=1e-5)


def test_clip_steps_never_steps_a_non_holonomic_robot_sideways():
    wp = np.array([[0.0, 0.1 * (k + 1), 0.0] for k in range(20)])  # straight to the left, facing ahead
    out = clip_steps(wp, 0.022, max_turn=0.284, holonomic=False)  # TurtleBot3 at 10 Hz
    d, dyaw, mid = _steps(out)
    lateral = -d[:, 0] * np.sin(mid) + d[:, 1] * np.cos(mid)
    forward = d[:, 0] * np.cos(mid) + d[:, 1] * np.sin(mid)
    assert np.abs(lateral).max() < 1e-6 and forward.min() >= 0.0
    assert np.abs(dyaw).max() <= 0.284 + 1e-6 and np.hypot(*d.T).max() <= 0.022 + 1e-6
    assert out[-1, 2] == pytest.approx(np.pi / 2, abs=1e-5) and out[-1, 1] > 0.2  # turned, then drove left


def test_stamp_and_input_checks_take_anything_and_never_raise():
    assert "must be a number" in check_stamp("abc", None, None, 0.5)
    assert "must be a number" in check_stamp(None, None, None, 0.5)
    assert "from the future: 99.000 s" in check_stamp(100.0, None, 1.0, 0.5)
    depth = np.ones((4, 4), np.float32)
    assert "dtype uint16, expected float metres" in check_inputs((depth * 1000).astype(np.uint16))
    assert "must hold real numbers, got dtype <U1" in check_inputs(np.array([["a", "b"]]))
    assert "must hold real numbers" in check_inputs(depth, target=["x", "y"])
    assert "non-finite depth (16 pixels)" in check_inputs(np.full((4, 4), 1e300))  # overflows float32
    assert "target must have shape (2,)" in check_inputs(depth, target=np.zeros(5))
    assert "rgb_size must be (W, H) in pixels, got (0, 0)" in check_inputs(depth, box=np.ones(4), rgb_size=(0, 0))
    assert check_inputs(depth, target=[1, 2], box=np.array([0, 0, 2, 2], np.int32), odom=[0, 0, 0]) is None
