"""Known-answer tests of the window logic on in-memory arrays (no files, no depth)."""

import math

import numpy as np
import pytest

from viden.data.track import DemoTrack, label_ends
from viden.data.windows import WindowConfig, context_indices, label_waypoints, make_window, window_starts


def straight(T=60, step=0.1, rate=10.0):
    """Walks along world x at ``step`` metres per frame; target never seen."""
    pose = np.stack([np.arange(T) * step, np.zeros(T), np.zeros(T)], -1)
    return DemoTrack(pose, np.full((T, 2), np.nan), np.zeros(T, bool), np.arange(T) / rate)


def quarter_turn(T=33, radius=2.0):
    """A 90-degree left turn on a circle of ``radius``: yaw goes 0 -> pi/2 over frames 0 .. T-1."""
    a = np.linspace(0.0, math.pi / 2, T)
    pose = np.stack([radius * np.sin(a), radius * (1 - np.cos(a)), a], -1)
    return DemoTrack(pose, np.full((T, 2), np.nan), np.zeros(T, bool), np.arange(T) / 10.0)


def test_straight_line_labels_are_evenly_spaced_on_x():
    track, cfg = straight(), WindowConfig()
    w = make_window(track, 5, cfg, np.random.default_rng(0))
    np.testing.assert_allclose(w.waypoints[:, 0], 0.1 * np.arange(1, 33), atol=1e-5)
    np.testing.assert_allclose(w.waypoints[:, 1:], 0.0, atol=1e-6)
    np.testing.assert_array_equal(w.waypoints_mask, 1.0)
    assert w.waypoints.shape == (32, 3) and w.waypoints.dtype == np.float32


def test_labels_are_in_the_body_frame_at_t():
    """Walking along world +y with yaw pi/2 is walking forward: labels lie on body +x."""
    T = 40
    pose = np.stack([np.full(T, 3.0), np.arange(T) * 0.2, np.full(T, math.pi / 2)], -1)
    wp, _ = label_waypoints(pose, 4, 8)
    np.testing.assert_allclose(wp[:, 0], 0.2 * np.arange(1, 9), atol=1e-5)
    np.testing.assert_allclose(wp[:, 1:], 0.0, atol=1e-5)


def test_quarter_turn_heading_ends_at_plus_half_pi():
    track = quarter_turn(T=33)
    wp, mask = label_waypoints(track.pose, 0, 32)
    assert wp[-1, 2] == pytest.approx(math.pi / 2, abs=1e-5)
    assert np.all(np.diff(wp[:, 2]) > 0)  # turning left all along
    np.testing.assert_allclose(wp[-1, :2], [2.0, 2.0], atol=1e-5)  # end of a left quarter circle of radius 2
    np.testing.assert_array_equal(mask, 1.0)


def test_window_near_the_end_is_padded_and_masked():
    track = straight(T=50)
    cfg = WindowConfig(horizon=32, min_future=8)
    t = 50 - 1 - 10  # 10 real future steps
    w = make_window(track, t, cfg, np.random.default_rng(0))
    np.testing.assert_array_equal(w.waypoints_mask, [1.0] * 10 + [0.0] * 22)
    np.testing.assert_allclose(w.waypoints[10:], np.repeat(w.waypoints[9:10], 22, 0))  # last pose repeated
    assert w.waypoints[9, 0] == pytest.approx(1.0, abs=1e-5)


def test_label_ends_stop_before_the_first_step_another_driver_took():
    demonstrated = np.array([1, 1, 0, 1, 1, 1, 0, 0, 1, 1], bool)
    np.testing.assert_array_equal(label_ends(10, demonstrated), [2, 2, 2, 6, 6, 6, 6, 7, 9, 9])
    np.testing.assert_array_equal(label_ends(4), [3, 3, 3, 3])  # a person's demo: every label may reach the end
    with pytest.raises(ValueError, match="demonstrated has 3 frames, the demo 4"):
        label_ends(4, np.ones(3, bool))


def test_windows_of_a_student_driven_demo_never_label_the_students_steps():
    """Frames 20-29 were driven by a policy: a label ends at frame 20 (the last pose the operator reached), and
    starts keep min_future real steps; without ``demonstrated`` the track is a person's demo as before."""
    T, cfg = 60, WindowConfig(horizon=32, min_future=8)
    demonstrated = np.ones(T, bool)
    demonstrated[20:30] = False
    base = straight(T)
    track = DemoTrack(base.pose, np.full((T, 2), np.nan), np.zeros(T, bool), base.stamp, demonstrated=demonstrated)
    starts = window_starts(T, cfg, track.label_end)
    np.testing.assert_array_equal(starts, [*range(0, 13), *range(30, 52)])  # 20 - 8 = 12; 59 - 8 = 51
    w = make_window(track, 5, cfg, np.random.default_rng(0))
    np.testing.assert_array_equal(w.waypoints_mask, [1.0] * 15 + [0.0] * 17)  # poses 6 .. 20
    np.testing.assert_allclose(w.waypoints[14:, 0], 1.5, atol=1e-5)  # frame 20, 15 steps of 0.1 m, held
    np.testing.assert_array_equal(window_starts(T, cfg, label_ends(T)), window_starts(T, cfg))
    a, ma = label_waypoints(base.pose, np.arange(40), 32)
    b, mb = label_waypoints(base.pose, np.arange(40), 32, label_ends(T))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ma, mb)


def test_window_starts_respect_min_future_and_never_leave_the_demo():
    cfg = WindowConfig(min_future=8)
    starts = window_starts(50, cfg)
    assert starts[0] == 0 and starts[-1] == 50 - 1 - 8
    assert len(window_starts(8, cfg)) == 0  # too short for any window
    for t in starts:
        _, mask = label_waypoints(straight(50).pose, t, cfg.horizon)
        assert mask.sum() >= 8


def test_context_indices_spacing_and_clamp_to_first_frame():
    np.testing.assert_array_equal(context_indices(10, np.full(4, 1)), [6, 7, 8, 9, 10])
    np.testing.assert_array_equal(context_indices(10, np.full(4, 3)), [0, 1, 4, 7, 10])  # -2 clamped to 0
    np.testing.assert_array_equal(context_indices(1, np.full(4, 1)), [0, 0, 0, 0, 1])
    np.testing.assert_array_equal(context_indices(10, np.array([2, 0, 1, 1])), [6, 8, 8, 9, 10])  # 0 = repeat
    np.testing.assert_array_equal(context_indices(3, np.zeros(0, int)), [3])  # C = 0


def test_target_context_uses_each_frames_own_body_frame_and_zeros_when_unseen():
    T = 20
    track0 = straight(T)
    target = np.stack([10.0 - track0.pose[:, 0], np.ones(T)], -1)  # static world target at (10, 1)
    visible = np.ones(T, bool)
    visible[8] = False
    target[9] = np.nan  # visible but NaN: treated as unseen
    track = DemoTrack(track0.pose, target, visible, track0.stamp)
    w = make_window(track, 10, WindowConfig(), np.random.default_rng(0))
    np.testing.assert_array_equal(w.context_idx, [6, 7, 8, 9, 10])
    np.testing.assert_array_equal(w.target_seen, [1, 1, 0, 0, 1])
    np.testing.assert_allclose(w.target[[0, 1, 4]], target[[6, 7, 10]], atol=1e-5)
    np.testing.assert_array_equal(w.target[2:4], 0.0)


def test_window_config_validates():
    with pytest.raises(ValueError, match="min_future"):
        WindowConfig(horizon=8, min_future=9)
    with pytest.raises(ValueError, match="spacing"):
        WindowConfig(spacing=0)
