"""Stops and limits of the runner's commands."""

from __future__ import annotations

import numpy as np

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
