"""The depth scan and the free distance per heading: known answers from analytic scenes."""

import math

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.scan import FreeView, depth_scan, free_distance, free_view
from viden.sim.camera import DepthCamera
from viden.sim.scene import Box, Scene, Target
from viden.sim.world import World

K = Intrinsics.zed_mini(48, 32)


def _depth(obstacles, height=0.3):
    scene = Scene("s", (0, 0, 0), Target((50.0, 50.0)), tuple(obstacles), fence=False, bounds=(-60, -60, 60, 60))
    return DepthCamera(K, height).render(World(scene), np.zeros(3))


def test_a_wall_ahead_is_one_point_per_column_at_its_distance():
    pts = depth_scan(_depth([Box(2.1, 0.0, 0.2, 8.0, 0.0, 1.0)]), K, 0.3)
    assert len(pts) == 48  # every column sees the wall
    np.testing.assert_allclose(pts[:, 0], 2.0, atol=1e-4)  # its near face
    # the columns' bearings span the 90 deg field of view: y = -(u - cx) x / fx at the column centres
    expected_y = -(np.arange(48) + 0.5 - K.cx) * 2.0 / K.fx
    np.testing.assert_allclose(pts[:, 1], expected_y, atol=1e-4)


def test_the_floor_and_what_is_too_high_or_too_low_are_not_obstacles():
    assert len(depth_scan(_depth([]), K, 0.3)) == 0  # the floor only
    curb = Box(2.1, 0.0, 0.2, 8.0, 0.0, 0.03)  # 3 cm: under the 5 cm band
    assert len(depth_scan(_depth([curb]), K, 0.3)) == 0
    assert len(depth_scan(_depth([Box(2.1, 0.0, 0.2, 8.0, 0.0, 0.2)]), K, 0.3)) == 48  # 20 cm counts
    with pytest.raises(ValueError, match="48x32"):
        depth_scan(np.zeros((10, 10)), K, 0.3)


def _floor_x(v: float, height: float = 0.3) -> float:
    """Where the ray of pixel row ``v`` (its centre) meets the floor, for the level camera K ``height`` m up."""
    return height * K.fy / (v + 0.5 - K.cy)


def test_free_view_spans_the_floor_below_the_camera_to_the_nearest_obstacle():
    near = _floor_x(K.height - 1)  # the image's lower edge: nearer than this passes under the view
    view = free_view(_depth([Box(2.1, 0.0, 0.2, 8.0, 0.0, 1.0)]), K, 0.3)  # a wall's near face 2 m ahead
    np.testing.assert_allclose(view.near, near, rtol=1e-4)
    np.testing.assert_allclose(view.far, 2.0, atol=1e-4)
    # the open floor: free to the farthest floor pixel within the camera's 10 m
    farthest = max(x for x in (_floor_x(v) for v in range(K.height) if v + 0.5 > K.cy) if x <= K.max_depth)
    open_floor = free_view(_depth([]), K, 0.3)
    np.testing.assert_allclose(open_floor.far, farthest, rtol=1e-4)
    assert 5.0 < farthest < 6.0


def test_a_point_is_seen_through_only_inside_the_free_interval_of_its_column():
    view = free_view(_depth([Box(2.1, 0.0, 0.2, 8.0, 0.0, 1.0)]), K, 0.3)
    pts = np.array(
        [
            [1.5, 0.0],  # between the floor's edge and the wall: seen through
            [1.5, 1.2],  # 39 degrees left, still in view
            [1.9, 0.0],  # within the 0.15 m margin of the wall
            [2.5, 0.0],  # behind the wall
            [0.45, 0.0],  # under the camera's view (its floor edge is 0.54 m ahead)
            [1.0, 1.5],  # 56 degrees left: out of the 90-degree view
            [1.5, 1.45],  # in the leftmost column, partly out of view
            [-1.0, 0.0],  # behind the robot
        ]
    )
    assert view.sees_through(pts, 0.15).tolist() == [True, True, False, False, False, False, False, False]
    blind = free_view(np.zeros((K.height, K.width)), K, 0.3)  # no valid pixel: nothing is seen
    assert not blind.sees_through(pts, 0.0).any()
    assert isinstance(blind, FreeView) and np.isinf(blind.near).all() and np.isneginf(blind.far).all()


def test_free_distance_of_a_disc_along_headings():
    pts = np.array([[2.0, 0.0], [2.0, 0.3]])
    d = free_distance(pts, np.array([0.0, math.pi / 2, math.pi]), radius=0.5, max_range=9.0)
    # straight ahead (2, 0) is met at 2 - 0.5 = 1.5, before (2, 0.3) at 2 - sqrt(0.5^2 - 0.3^2) = 1.6
    assert d[0] == pytest.approx(1.5)
    assert d[1] == pytest.approx(9.0) and d[2] == pytest.approx(9.0)  # sideways and backwards: nothing
    assert free_distance(np.array([[2.0, 0.3]]), np.array([0.0]), 0.5)[0] == pytest.approx(1.6)
    assert free_distance(np.array([[-0.2, 0.0]]), np.array([0.0]), 0.5)[0] == pytest.approx(10.0)  # left behind
    assert free_distance(np.zeros((0, 2)), np.array([0.0, 1.0]), 0.5, 4.0).tolist() == [4.0, 4.0]
