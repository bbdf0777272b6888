"""The obstacle memory: points carried by odometry, forgotten by age and on jumps, the same online and offline."""

from __future__ import annotations

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.scan import FreeView
from viden.scanmemory import RasterGrid, ScanMemory, window_points


def test_a_point_passed_is_carried_by_odometry_and_forgotten_when_old():
    mem = ScanMemory(memory_s=1.0)
    np.testing.assert_allclose(mem.add(0.0, [[2.0, 1.0]], np.zeros(3)), [[2.0, 1.0]])
    # 1.5 m forward and a quarter turn left in six frames: the point (2, 1) of the start frame is now 1 m ahead and
    # 0.5 m to the right ...
    for k in range(1, 7):
        out = mem.add(0.1 * k, np.zeros((0, 2)), np.array([0.25 * k, 0.0, np.pi / 12 * k]))
    np.testing.assert_allclose(out, [[1.0, -0.5]], atol=1e-12)
    # ... and gone 1.1 s after it was seen
    assert mem.add(1.1, np.zeros((0, 2)), np.array([1.5, 0.1, np.pi / 2])).shape == (0, 2)


def test_an_odometry_jump_or_missing_odometry_clears_the_memory():
    mem = ScanMemory(memory_s=6.0)
    mem.add(0.0, [[2.0, 0.0]], np.zeros(3))
    assert len(mem.add(0.1, [[3.0, 0.0]], np.array([0.1, 0.0, 0.0]))) == 2
    np.testing.assert_allclose(mem.add(0.2, [[1.0, 1.0]], np.array([5.0, 0.0, 0.0])), [[1.0, 1.0]])  # 4.9 m jump
    mem.add(0.3, [[1.0, 0.0]], np.array([5.0, 0.0, 0.0]))
    np.testing.assert_allclose(mem.add(0.4, [[4.0, 0.0]], None), [[4.0, 0.0]])  # motion unknown
    assert len(mem.add(0.5, [[4.0, 0.0]], np.array([5.0, 0.0, 0.0]))) == 1
    with pytest.raises(ValueError, match="memory_s"):
        ScanMemory(float("nan"))


def test_window_points_is_what_the_online_memory_holds_at_every_frame():
    rng = np.random.default_rng(0)
    n = 80
    steps = np.stack([rng.uniform(0.0, 0.1, n), rng.uniform(-0.02, 0.02, n), rng.uniform(-0.1, 0.1, n)], axis=1)
    pose = np.cumsum(steps, axis=0)
    pose[50:] += [3.0, 0.0, 0.0]  # an odometry reset at frame 50
    stamp = np.arange(n) * 0.1 + rng.uniform(0, 0.02, n)
    scans = [rng.uniform(-3, 3, (int(rng.integers(0, 6)), 2)) for _ in range(n)]
    mem = ScanMemory(memory_s=2.0)
    for t in range(n):
        online = mem.add(stamp[t], scans[t], pose[t])
        offline = window_points(scans, pose, stamp, t, 2.0)
        np.testing.assert_allclose(offline, online, atol=1e-9)
    assert len(window_points(scans, pose, stamp, 50, 2.0)) == len(scans[50])  # nothing carried across the reset


def test_the_raster_puts_each_point_in_its_cell():
    grid = RasterGrid(ahead=6.0, behind=2.0, side=4.0, cell=0.25)
    assert grid.shape == (32, 32)
    r = grid.raster(np.array([[0.1, 0.1], [5.9, -3.9], [-1.9, 3.9], [6.1, 0.0], [0.0, 4.2]]))
    assert r.dtype == np.float32 and r.sum() == 3.0  # the last two lie outside
    assert r[8, 15] == r[31, 31] == r[0, 0] == 1.0  # x = 0.1: row (0.1 + 2) // 0.25; y = 0.1: col (4 - 0.1) // 0.25
    with pytest.raises(ValueError, match="cell"):
        RasterGrid(cell=float("inf"))


def test_a_held_scan_outlives_memory_s_until_the_robot_has_moved_hold_m():
    from viden.scanmemory import ScanMemory

    wall = np.array([[1.0, 0.0]])
    for hold_m, kept in ((0.0, False), (0.5, True)):
        m = ScanMemory(1.0, hold_m=hold_m)
        m.add(0.0, wall, np.zeros(3))
        for i in range(1, 31):  # 3 s turning on the spot, 0.1 rad a frame: no travel
            pts = m.add(0.1 * i, np.zeros((0, 2)), np.array([0.0, 0.0, 0.1 * i]))
        assert (len(pts) == 1) is kept
    m = ScanMemory(1.0, hold_m=0.5)
    m.add(0.0, wall, np.zeros(3))
    for i in range(1, 21):  # then 0.6 m on in 2 s: older than 1 s and moved more than 0.5 m since
        pts = m.add(0.1 * i, np.zeros((0, 2)), np.array([0.03 * i, 0.0, 0.0]))
    assert len(pts) == 0
    assert len(ScanMemory(0.0, hold_m=0.5).add(0.0, wall, np.zeros(3))) == 1  # no memory: the current frame only


def test_points_the_camera_sees_through_are_forgotten_for_good_and_the_rest_kept():
    camera = Intrinsics.zed_mini(32, 32)
    floor = FreeView(camera, 0.0, near=np.full(32, 0.5), far=np.full(32, 5.0))  # the floor seen 0.5-5 m ahead
    mem = ScanMemory(memory_s=6.0)
    mem.add(0.0, [[1.5, 0.0], [1.0, 2.0], [0.3, 0.0], [6.0, 0.0]], np.zeros(3))
    # seen through: (1.5, 0); out of the view, under it and beyond what it sees: kept. This frame's point is new.
    out = mem.add(0.1, [[4.0, 0.0]], np.zeros(3), view=floor, clear_margin=0.15)
    np.testing.assert_allclose(out, [[1.0, 2.0], [0.3, 0.0], [6.0, 0.0], [4.0, 0.0]])
    np.testing.assert_allclose(mem.add(0.2, np.zeros((0, 2)), np.zeros(3)), out)  # gone for good
    # the robot 1 m on: (4, 0), now 3 m ahead, is in the free interval too
    out = mem.add(0.3, np.zeros((0, 2)), np.array([1.0, 0.0, 0.0]), view=floor, clear_margin=0.15)
    np.testing.assert_allclose(out, [[0.0, 2.0], [-0.7, 0.0], [5.0, 0.0]])
