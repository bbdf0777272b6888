"""The obstacle memory: points carried by odometry, forgotten by age and on jumps, the same online and offline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.scan import FreeView
from viden.scanmemory import RasterGrid, ScanMemory, SearchState, search_states, window_points, window_rasters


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
    grid = RasterGrid(ahead=3.0, behind=1.0, side=2.0, cell=0.25)
    rasters = window_rasters(scans, pose, stamp, 2.0, grid)  # once per recording: what each window would make
    assert rasters.shape == (n, *grid.shape) and rasters.dtype == np.uint8
    for t in range(n):
        np.testing.assert_array_equal(rasters[t], grid.raster(window_points(scans, pose, stamp, t, 2.0)))
    assert rasters[60].any() and rasters.sum() > 100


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


def test_the_search_state_is_the_operators_goal_rule_seen_remembered_searching_then_looking_around():
    """Seen: no search. Remembered (2 s here): no search, until it is within 0.8 m of the spot a second on: it
    looks around (its own place, flag 1) for 3 s, then searches 6 m ahead, keeps that point in the odometry frame,
    looks around within 1 m of it, and then sets the next point 6 m ahead of where it faces."""
    s = SearchState(6.0, look_s=3.0, target_memory_s=2.0, stop_distance=0.5)

    def step(stamp, pose, target=None):
        point, flag = s.update(stamp, np.array(pose, float), None if target is None else np.array(target, float))
        assert point.dtype == np.float32
        return point, flag

    assert step(0.0, [0, 0, 0], [2.0, 0.5])[1] == 0.0  # seen
    assert step(0.5, [0.5, 0, 0])[1] == 0.0  # remembered at (2, 0.5), 1.6 m off
    point, flag = step(1.5, [1.3, 0.4, 0])  # 0.7 m from it, 1.5 s on: looks around
    assert flag == 1.0 and not point.any()
    for stamp, yaw in ((3.0, 0.4), (4.4, 0.8)):
        point, flag = step(stamp, [1.3, 0.4, yaw])
        assert flag == 1.0 and not point.any()
    np.testing.assert_allclose(step(4.6, [1.3, 0.4, 1.2])[0], [6.0, 0.0], atol=1e-5)  # 3 s on: searches 6 m ahead
    heading = np.array([math.cos(1.2), math.sin(1.2)])
    for k in range(1, 11):  # walks 0.5 m a frame towards it: the point is kept
        at = np.array([1.3, 0.4]) + 0.5 * k * heading
        point, flag = step(4.6 + 0.1 * k, [*at, 1.2])
        np.testing.assert_allclose(point, [6.0 - 0.5 * k, 0.0], atol=1e-5)
    point, flag = step(5.7, [*(at + 0.5 * heading), 1.2])  # 0.5 m from it: looks around
    assert flag == 1.0 and not point.any()
    np.testing.assert_allclose(step(8.8, [*(at + 0.5 * heading), 1.6])[0], [6.0, 0.0], atol=1e-5)  # the next one
    assert step(8.9, [*(at + 0.5 * heading), 1.6], [2.0, 0.0])[1] == 0.0  # seen again: the search ends


def test_the_search_state_forgets_on_request_on_a_jump_and_without_odometry():
    s = SearchState(6.0, look_s=2.0)
    s.update(0.0, np.zeros(3), np.array([4.0, 0.0]))
    assert s.update(0.1, np.zeros(3), None)[1] == 0.0  # remembered
    point, flag = s.update(0.2, np.zeros(3), None, forget=True)  # the runner gave it up: looks around
    assert flag == 1.0 and not point.any()
    np.testing.assert_allclose(s.update(2.3, np.zeros(3), None)[0], [6.0, 0.0])  # 2 s on: searches
    np.testing.assert_allclose(s.update(2.4, np.array([0.5, 0, 0]), None)[0], [5.5, 0.0])
    np.testing.assert_allclose(s.update(2.5, np.array([3.0, 0, 0]), None)[0], [6.0, 0.0])  # a 2.5 m jump: anew
    for stamp in (2.6, 2.7):  # no odometry: a point 6 m ahead every frame
        np.testing.assert_allclose(s.update(stamp, None, None)[0], [6.0, 0.0])


def test_a_search_point_given_up_is_a_look_around_then_a_new_point_ahead():
    s = SearchState(6.0, look_s=2.0)
    np.testing.assert_allclose(s.update(0.0, np.zeros(3), None)[0], [6.0, 0.0])
    assert s.mode == "search"
    on = np.array([0.5, 0.0, 0.3])  # walked 0.5 m and turned a little: the kept point is 5.5 m off, to the right
    kept = s.update(0.1, on, None)[0]
    assert kept[1] < 0 and np.hypot(*kept) == pytest.approx(5.5)
    point, flag = s.update(0.2, on, None, give_up=True)  # looks around at its own place
    assert (flag, s.mode) == (1.0, "look") and not point.any()
    np.testing.assert_allclose(s.update(2.3, on, None)[0], [6.0, 0.0], atol=1e-6)  # then 6 m ahead of now
    s.update(2.4, on, np.array([3.0, 0.0]))  # a sighting is not a search point: giving it up does nothing
    s.give_up(2.5)
    point, flag = s.update(2.5, on, None)
    assert (flag, s.mode) == (0.0, "memory")


def test_the_search_state_of_a_recording_is_the_operators_own_goal_frame_for_frame(monkeypatch):
    """The operator's controller runs the rule while it walks; replayed on what the walk recorded (stamps, the
    controller's poses, its detections) it gives the controller's own goal at every frame it searched or looked
    around, and no search at every other."""
    from viden.demos.reactive import ReactiveController
    from viden.demos.synth import SynthSettings, make_demo

    modes: list[tuple[str, np.ndarray]] = []
    goal = ReactiveController._goal

    def spy(self, target, stamp, pose):
        out = goal(self, target, stamp, pose)
        modes.append((out[1], np.array(out[0])))
        return out

    monkeypatch.setattr(ReactiveController, "_goal", spy)
    settings = SynthSettings(camera=Intrinsics.zed_mini(32, 32))
    counts = {"search": 0, "look": 0}
    for index, task in ((1, "explore"), (1, "target")):
        modes.clear()
        _, gt = make_demo(5, index, task, settings)
        walk = gt.walk
        target = walk.frames["target"]
        seen = np.isfinite(target).all(axis=1)
        points, flags = search_states(walk.stamp, walk.pose, target, seen, SearchState(6.0))
        assert len(modes) == len(walk.stamp)
        for t, (mode, g) in enumerate(modes):
            assert flags[t] == float(mode in ("search", "look")), (task, t, mode)
            if flags[t]:
                counts[mode] += 1
                np.testing.assert_allclose(points[t], g, atol=1e-5)
    assert counts["search"] > 50 and counts["look"] > 10
