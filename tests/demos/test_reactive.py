"""The map-free controller: straight to a visible target, around what it sees, searching, standing at the end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.demos.reactive import ReactiveController, ReactiveParams
from viden.sim.camera import DepthCamera
from viden.sim.scene import Box, Scene, Target
from viden.sim.world import World

K = Intrinsics.zed_mini(64, 48)


def _controller(**kw) -> ReactiveController:
    return ReactiveController(ReactiveParams(**kw), K, camera_height=0.3)


def _depth(obstacles) -> np.ndarray:
    scene = Scene("r", (0, 0, 0), Target((50.0, 50.0)), tuple(obstacles), fence=False, bounds=(-60, -60, 60, 60))
    return DepthCamera(K, 0.3).render(World(scene), np.zeros(3))


def test_a_visible_target_in_the_open_is_approached_straight_at_full_speed():
    c = _controller(max_speed=1.0)
    plan = c.step(_depth([]), 0.0, target=np.array([3.0, 0.0]))
    assert plan.mode == "target" and plan.speed == pytest.approx(1.0, abs=0.01)  # (the raster bends it < 5 deg)
    np.testing.assert_allclose(plan.waypoints[:, 1], 0.0, atol=0.06)  # a straight line (the raster's 0.1 m cells)
    # 1 m/s x 0.1 s per waypoint until stop_distance (0.5 m) short of the target: 2.5 m, then standing
    np.testing.assert_allclose(plan.waypoints[:10, 0], 0.1 * np.arange(1, 11), atol=0.06)
    np.testing.assert_allclose(plan.waypoints[25:, 0], 2.5, atol=0.06)


def test_a_crate_in_the_way_is_passed_on_a_side_with_the_clearance_kept():
    crate = Box(2.0, 0.0, 0.6, 1.2, 0.0, 1.0)  # 0.6 m deep, 1.2 m wide, near face 1.7 m ahead
    c = _controller()
    plan = c.step(_depth([crate]), 0.0, target=np.array([4.5, 0.0]))
    assert plan.mode == "target" and abs(plan.heading) > math.radians(10)  # it turns off the straight line
    world = World(Scene("r", (0, 0, 0), Target((50.0, 50.0)), (crate,), fence=False, bounds=(-60, -60, 60, 60)))
    clearance = world.clearance(plan.route, include_target=False)
    assert clearance.min() > 0.35  # the route keeps the footprint off the crate
    assert abs(plan.route[-1, 1]) < 0.6 and plan.route[-1, 0] > 3.5  # and ends behind it, near the target


def test_within_the_stop_distance_it_stands_facing_the_target():
    c = _controller(stop_distance=0.5)
    plan = c.step(_depth([]), 0.0, target=np.array([0.4, 0.3]))
    assert plan.mode == "arrived" and plan.speed == 0.0
    np.testing.assert_allclose(plan.waypoints[:, :2], 0.0)
    assert plan.waypoints[-1, 2] == pytest.approx(math.atan2(0.3, 0.4), abs=1e-6)  # turned to face it


def test_a_lost_target_is_remembered_then_searched_for_ahead_then_looked_around_for():
    c = _controller(target_memory_s=2.0, look_s=3.0, search_distance=6.0)
    c.step(_depth([]), 0.0, target=np.array([5.0, 1.0]))
    plan = c.step(_depth([]), 0.5, target=None, pose=np.array([0.5, 0.0, 0.0]))
    assert plan.mode == "memory"
    np.testing.assert_allclose(plan.goal, [4.5, 1.0])  # the remembered target, carried by the pose
    plan = c.step(_depth([]), 3.0, target=None, pose=np.array([1.0, 0.0, 0.0]))
    assert plan.mode == "search"  # forgotten after 2 s: on ahead, 6 m along the heading
    np.testing.assert_allclose(plan.goal, [6.0, 0.0])
    plan = c.step(_depth([]), 3.1, target=None, pose=np.array([6.5, 0.0, 0.0]))
    assert plan.mode == "look" and plan.speed == 0.0  # at the search point: turn on the spot
    assert c.step(_depth([]), 5.0, None, np.array([6.5, 0.0, 0.5])).mode == "look"
    assert c.step(_depth([]), 6.2, None, np.array([6.5, 0.0, 1.0])).mode == "search"  # 3 s later: on


def test_with_target_gate_m_a_sighting_of_what_stands_in_front_of_the_person_is_not_headed_for():
    for gate, mode, goal in ((0.0, "target", [2.0, 0.5]), (1.0, "memory", [5.9, 1.0])):
        c = _controller(target_gate_m=gate)
        c.step(_depth([]), 0.0, target=np.array([6.0, 1.0]))
        plan = c.step(_depth([]), 0.1, target=np.array([2.0, 0.5]), pose=np.array([0.1, 0.0, 0.0]))  # a tree
        assert plan.mode == mode
        np.testing.assert_allclose(plan.goal, goal, atol=1e-9)


def test_with_look_s_zero_a_search_point_reached_leads_on_to_the_next_one_ahead():
    c = _controller(look_s=0.0, search_distance=6.0)
    assert c.step(_depth([]), 0.0, target=None, pose=np.zeros(3)).mode == "search"
    plan = c.step(_depth([]), 6.0, target=None, pose=np.array([5.5, 0.0, math.pi / 2]))
    assert plan.mode == "search" and plan.speed > 0  # no turning on the spot: on, 6 m along the new heading
    np.testing.assert_allclose(plan.goal, [6.0, 0.0], atol=1e-9)


def test_a_forward_search_keeps_no_search_point_it_is_always_ahead_of_the_heading():
    kept, forward = _controller(search_distance=6.0), _controller(search_distance=6.0, search="ahead")
    for c in (kept, forward):
        c.step(_depth([]), 0.0, target=None, pose=np.zeros(3))  # the search point is set 6 m ahead: (6, 0)
    turned = np.array([1.0, 0.0, math.pi / 2])  # 1 m on, now facing +y
    np.testing.assert_allclose(kept.step(_depth([]), 1.0, None, turned).goal, [0.0, -5.0], atol=1e-9)
    np.testing.assert_allclose(forward.step(_depth([]), 1.0, None, turned).goal, [6.0, 0.0], atol=1e-9)
    with pytest.raises(ValueError, match="search must be one of"):
        _controller(search="forward")


def test_a_farthest_search_heads_through_the_opening_of_a_wall_ahead():
    """A wall 3 m ahead with an opening from 0.4 to 2.0 m to the left: the opening spans the bearings 7.6-33.7 deg.
    The freest bearing is the first one, from straight ahead, whose whole window (7 columns of 1/32 rad here)
    looks through it: within the opening, inset by about half the window. The search point lies 6 m along it;
    with the opening on the right it is mirrored; with no wall it is straight ahead."""
    inset = 2.5 / K.fx  # half the window, less a column for the raster
    for side in (1.0, -1.0):
        c = _controller(search_distance=6.0, search="farthest")
        lo, hi = (0.4, 2.0) if side > 0 else (-2.0, -0.4)  # the opening's edges (y)
        wall = [Box(3.2, (lo - 10) / 2, 0.4, lo + 10, 0.0, 1.0), Box(3.2, (hi + 10) / 2, 0.4, 10 - hi, 0.0, 1.0)]
        goal = c.step(_depth(wall), 0.0, target=None, pose=np.zeros(3)).goal
        assert float(np.hypot(*goal)) == pytest.approx(6.0)
        bearing = side * math.atan2(goal[1], goal[0])
        assert math.atan2(0.4, 3.0) + inset < bearing < math.atan2(2.0, 3.0) - inset
    goal = _controller(search_distance=6.0, search="farthest").step(_depth([]), 0.0, None, np.zeros(3)).goal
    np.testing.assert_allclose(goal, [6.0, 0.0], atol=0.1)


def _looked_around(c: ReactiveController, obstacles, target: np.ndarray):
    """The plan after turning to look left and right (the memory then holds all of a wall 4 m to each side)."""
    scene = Scene("r", (0, 0, 0), Target((50.0, 50.0)), tuple(obstacles), fence=False, bounds=(-60, -60, 60, 60))
    camera, world = DepthCamera(K, 0.3), World(scene)
    for i, yaw in enumerate((-0.8, 0.8, 0.0)):
        pose = np.array([0.0, 0.0, yaw])
        plan = c.step(camera.render(world, pose), 0.1 * i, target=None if yaw else target, pose=pose)
    return plan


def test_with_detour_a_doorway_is_taken_instead_of_the_way_round_its_wall():
    """A wall 2 m ahead, 4 m to each side (seen to about 3 m), with a 1.0 m doorway: too narrow at the full margin
    (a 0.7 m robot needs 1.0 m there), wide enough at the tight one. By default the route goes round the end of what
    was seen of the wall (8.3 m against the doorway's 4.9: it ends at the goal, so the tight margin is not tried);
    with ``detour=1.5`` that is a detour (8.3 > 1.5 x 4.9 + 1) and the route goes through the doorway's middle."""
    wall = [Box(2.2, 2.25, 0.4, 3.5, 0.0, 1.0), Box(2.2, -2.25, 0.4, 3.5, 0.0, 1.0)]
    target = np.array([5.0, 0.0])
    around = _looked_around(_controller(), wall, target)
    assert np.abs(around.route[:, 1]).max() > 2.5  # round the end of what it saw of the wall
    through = _looked_around(_controller(detour=1.5), wall, target)
    at_wall = np.abs(through.route[:, 0] - 2.2) < 0.3
    assert at_wall.any() and np.abs(through.route[at_wall, 1]).max() < 0.15  # the doorway's middle
    assert np.hypot(*np.diff(through.route, axis=0).T).sum() < 5.5 and through.route[-1, 0] > 4.0


def test_params_are_validated_by_name():
    with pytest.raises(ValueError, match="margin"):
        ReactiveParams(margin=-0.1)
