"""Candidate selection and the collision monitor: known answers on hand-built scans and an analytic wall."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.deploy.runner import PolicyRunner
from viden.deploy.selection import (
    MonitorParams,
    SelectionParams,
    Zone,
    monitor,
    open_bearing,
    path_clearance,
    points_in_polygon,
    retime,
    select,
    turn_in_place,
)
from viden.deploy.settings import RunnerSettings
from viden.errors import ConfigError

R = 0.35  # the Go2's footprint radius


def straight(n: int = 16, step: float = 0.1) -> np.ndarray:
    """(n, 3) straight ahead, ``step`` metres per frame."""
    x = step * np.arange(1, n + 1)
    return np.stack([x, np.zeros(n), np.zeros(n)], axis=-1)


def arc(side: float, n: int = 16, step: float = 0.1, deg: float = 50.0) -> np.ndarray:
    """(n, 3) ``step`` metres per frame at ``deg`` to ``side`` (+1 left, -1 right) for 16 frames, then straight on."""
    heading = np.where(np.arange(n) < 16, side * math.radians(deg), 0.0)
    xy = np.cumsum(step * np.stack([np.cos(heading), np.sin(heading)], axis=-1), axis=0)
    return np.concatenate([xy, np.zeros((n, 1))], axis=-1)


def wall(distance: float = 1.0, half_width: float = 0.5) -> np.ndarray:
    """(N, 2) scan points of a wall ``distance`` ahead, ``half_width`` to each side (every 2 cm)."""
    y = np.arange(-half_width, half_width + 1e-9, 0.02)
    return np.stack([np.full_like(y, distance), y], axis=-1)


def test_clearance_of_a_path_is_its_distance_to_the_nearest_point():
    paths = straight()[None, :, :2]
    np.testing.assert_allclose(path_clearance(paths, np.array([[0.5, 0.3]])), [0.3])
    np.testing.assert_allclose(path_clearance(paths, np.array([[2.0, 0.0]])), [0.4])  # beyond the end: 2.0 - 1.6
    np.testing.assert_allclose(path_clearance(paths, np.array([[-0.2, 0.0]])), [0.2])  # the path starts at the robot
    assert path_clearance(paths, np.zeros((0, 2)))[0] == math.inf


def test_a_wall_straight_ahead_rejects_the_straight_candidate_and_keeps_a_clear_side():
    paths = np.stack([straight(), arc(+1), arc(-1)])[:, :, :2]
    pts = wall(1.0, half_width=0.3)
    pts = np.concatenate([pts, [[0.8, -1.0]]])  # a post on the right, next to the right arc
    choice = select(paths, pts, np.array([2.5, 0.0]), R, SelectionParams())
    assert choice.rejected.tolist() == [True, False, True]
    assert choice.index == 1 and choice.side == 1
    assert choice.clearance[0] == pytest.approx(0.0, abs=1e-9)  # it runs through the wall


def test_an_empty_scene_keeps_the_candidate_closest_to_the_goal():
    paths = np.stack([straight(), arc(+1), arc(-1)])[:, :, :2]
    goal = np.array([1.2, -1.0])
    choice = select(paths, np.zeros((0, 2)), goal, R, SelectionParams())
    assert choice.index == 2 and not choice.rejected.any()
    # with the goal masked: the candidate nearest the candidates' mean end point (the straight one)
    assert select(paths, np.zeros((0, 2)), None, R, SelectionParams()).index == 0


def test_hysteresis_keeps_the_previous_side_unless_the_other_is_much_better():
    paths = np.stack([arc(+1), arc(-1)])[:, :, :2]
    goal = np.array([2.0, -0.1])  # the right arc ends 0.16 m nearer the goal than the left one
    p = SelectionParams(hysteresis=0.3)
    assert select(paths, np.zeros((0, 2)), goal, R, p, previous_side=0).index == 1
    assert select(paths, np.zeros((0, 2)), goal, R, p, previous_side=+1).index == 0  # 0.16 < 0.3 m: stay left
    assert select(paths, np.zeros((0, 2)), goal, R, replace(p, hysteresis=0.1), previous_side=+1).index == 1


def test_with_the_goal_masked_no_side_is_kept():
    paths = np.stack([arc(+1, deg=10), arc(-1, deg=30), arc(-1, deg=60)])[:, :, :2]
    p, empty, ahead = SelectionParams(hysteresis=10.0), np.zeros((0, 2)), np.array([5.0, 0.0])
    # a goal straight ahead: the slight left turn ends nearest it, and the hysteresis holds a previous right
    assert select(paths, empty, ahead, R, p).index == 0
    assert select(paths, empty, ahead, R, p, previous_side=-1).index == 1
    # the goal masked: the typical plan (nearest the mean end point) is the right turn, and a previous left does
    # not hold (no line to keep a side of: holding the turn's side circles the robot); the side of the last
    # choice made with a goal is kept for when the goal is back
    assert select(paths, empty, None, R, p).index == 1
    choice = select(paths, empty, None, R, p, previous_side=+1)
    assert choice.index == 1 and choice.side == +1


def test_prefer_policy_keeps_the_mode_most_candidates_fall_in_whatever_the_goal():
    # five candidates swing left (round an obstacle), two go straight at the goal, one swings right
    paths = np.stack([arc(+1, deg=d) for d in (40, 45, 50, 55, 60)] + [straight(), straight(), arc(-1)])[:, :, :2]
    goal, empty = np.array([1.6, 0.0]), np.zeros((0, 2))
    assert select(paths, empty, goal, R, SelectionParams()).index == 5  # the goal's: the first straight one
    # the medoid: the 45-degree arc (summed end-point distances to all eight, by hand: 40 deg 5.84 m, 45 deg 5.78,
    # 50 deg 5.99, 55 deg 6.47, 60 deg 7.21, straight 8.10, right 14.94)
    p = SelectionParams(prefer="policy")
    assert select(paths, empty, goal, R, p).index == 1
    assert select(paths, empty, None, R, p).index == 1  # the goal plays no part
    assert select(paths, empty, goal, R, p, previous_side=-1).index == 1  # nor a previous side
    # selection still vetoes: a post among the left arcs' ends rejects all five, and the candidate next in the
    # medoid order that clears it wins: the first straight one
    post = (paths[1, -1] + np.array([-0.2, 0.2]))[None]
    choice = select(paths, post, goal, R, p)
    assert choice.rejected.tolist() == [True] * 5 + [False] * 3 and choice.index == 5
    with pytest.raises(ConfigError, match="prefer='nearest'"):
        SelectionParams(prefer="nearest")


def test_prefer_sample_drives_the_first_candidate_unless_it_is_rejected():
    # the first candidate swings right (the single-sample runner's draw), five left, two straight at the goal
    paths = np.stack([arc(-1)] + [arc(+1, deg=d) for d in (40, 45, 50, 55, 60)] + [straight(), straight()])[:, :, :2]
    goal, empty = np.array([1.6, 0.0]), np.zeros((0, 2))
    p = SelectionParams(prefer="sample")
    assert select(paths, empty, goal, R, p).index == 0  # neither the goal's (6) nor the medoid (2) wins
    assert select(paths, empty, goal, R, p, previous_side=+1).index == 0  # no side is held
    # a post at the first candidate's end vetoes it alone: the medoid of the rest, the 45-degree arc, is driven
    post = (paths[0, -1] + np.array([0.0, -0.1]))[None]
    choice = select(paths, post, goal, R, p)
    assert choice.rejected.tolist() == [True] + [False] * 7 and choice.index == 2


def test_when_all_are_rejected_the_clearest_is_driven_if_its_next_steps_keep_the_radius():
    paths = np.stack([straight(), arc(+1), arc(-1)])[:, :, :2]
    far_wall = wall(1.0, half_width=3.0)  # every path reaches it within 16 steps; none within 5 (0.5 m)
    assert select(paths, far_wall, np.array([2.5, 0.0]), R, SelectionParams()).index is None  # default: stop
    choice = select(paths, far_wall, np.array([2.5, 0.0]), R, SelectionParams(commit_steps=5))
    assert choice.rejected.all() and choice.fallback and choice.index == 1  # the left arc only grazes it
    assert select(paths, far_wall, None, R, SelectionParams(commit_steps=16)).index is None


def test_every_candidate_blocked_gives_no_choice():
    paths = np.stack([straight(), arc(+1), arc(-1)])[:, :, :2]
    choice = select(paths, wall(0.6, half_width=2.0), np.array([2.5, 0.0]), R, SelectionParams())
    assert choice.index is None and choice.rejected.all()


def test_points_in_a_polygon():
    square = np.array([[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]])
    inside = points_in_polygon(np.array([[0.0, 0.0], [0.9, 0.9], [1.1, 0.0], [0.0, -1.5]]), square)
    assert inside.tolist() == [True, True, False, False]


def test_a_point_in_the_stop_zone_stops_and_one_in_the_slowdown_zone_slows():
    p = MonitorParams(enabled=True, min_points=1, slowdown_ratio=0.5)
    plan = straight()
    # the stop zone reaches 0.15 m beyond the footprint ahead: x <= 0.5 m
    _, why, speed = monitor(plan, np.array([[0.45, 0.1]]), R, p)
    assert why.startswith("monitor: 1 depth points in the stop zone") and speed == 0.0
    slowed, why, speed = monitor(plan, np.array([[0.8, 0.0]]), R, p)  # slow-down zone: x <= 0.95 m
    assert why is None and speed == 0.5
    np.testing.assert_allclose(slowed[:, 0], 0.05 * np.arange(1, 17), atol=1e-6)  # half the speed, same path
    same, why, speed = monitor(plan, np.array([[1.2, 0.0], [0.3, 0.9]]), R, p)  # outside both zones
    assert why is None and speed == 1.0 and np.array_equal(same, plan)
    few = MonitorParams(enabled=True, min_points=3)
    assert monitor(plan, np.array([[0.45, 0.0], [0.4, 0.0]]), R, few)[1] is None  # 2 points: noise


def test_a_polygon_zone_replaces_the_rectangle():
    z = Zone(ahead=0, behind=0, side=0, polygon=((0, -0.1), (2, -0.1), (2, 0.1), (0, 0.1)))
    assert z.count(np.array([[1.5, 0.0], [0.2, 0.3]]), R) == 1
    with pytest.raises(ValueError, match="polygon needs >= 3"):
        Zone(0, 0, 0, polygon=((0, 0), (1, 1)))


def test_retime_follows_the_same_path_slower():
    wp = arc(+1)
    slow = retime(wp, 0.5)
    np.testing.assert_allclose(slow[1], wp[0], atol=1e-6)  # step 2 at half speed = step 1 of the plan
    np.testing.assert_allclose(slow[-1], wp[7], atol=1e-6)
    np.testing.assert_allclose(retime(wp, 1.0), wp, atol=1e-6)


def test_the_most_open_bearing_is_beside_a_wall_ahead_on_the_goals_side():
    wall = np.stack([np.full(201, 0.5), np.linspace(-1.0, 1.0, 201)], axis=-1)  # 0.5 m ahead, 2 m wide
    bearing, free = open_bearing(wall, R + 0.1, goal=np.array([3.0, 0.5]))
    # straight on is blocked at 0.5 m, 80 degrees at about 0.3 m; 90 degrees to either side passes the wall's
    # edge-on line at 0.5 m > 0.45 m, and the goal is to the left
    assert bearing == pytest.approx(math.pi / 2) and free == 2.0
    assert open_bearing(wall, R + 0.1, goal=np.array([3.0, -0.5]))[0] == pytest.approx(-math.pi / 2)
    assert open_bearing(np.zeros((0, 2)), R, goal=None) == (0.0, 2.0)  # nothing seen: straight on


def test_a_turn_in_place_stays_put_and_turns_at_the_rate_limit():
    wp = turn_in_place(-0.5, 8, 0.15)
    np.testing.assert_allclose(wp[:, :2], 0.0)
    np.testing.assert_allclose(wp[:, 2], [-0.15, -0.3, -0.45, -0.5, -0.5, -0.5, -0.5, -0.5], atol=1e-6)


def test_bad_parameters_name_their_field():
    with pytest.raises(ValueError, match=r"margin=-0\.1"):
        SelectionParams(margin=-0.1)
    with pytest.raises(ValueError, match="slowdown_ratio=0"):
        MonitorParams(slowdown_ratio=0)
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['radius'\]"):
        RunnerSettings(selection={"radius": 1.0})
    with pytest.raises(ValueError, match="candidates=0"):
        RunnerSettings(candidates=0)
    with pytest.raises(ValueError, match=r"memory_s=-1"):
        RunnerSettings(memory_s=-1.0)
    with pytest.raises(ValueError, match="escape_s=nan"):
        MonitorParams(escape_s=float("nan"))
    with pytest.raises(ValueError, match=r"runner\.monitor: invalid progress_near=0\.0"):
        MonitorParams(progress_near=0.0)
    with pytest.raises(ValueError, match=r"memory_clear_m=-0\.1"):
        RunnerSettings(memory_clear_m=-0.1)


def test_the_former_selection_history_loads_at_zero_and_names_memory_s_otherwise():
    assert RunnerSettings(selection={"history": 0, "margin": 0.2}).selection.margin == 0.2  # earlier artifacts
    with pytest.raises(ValueError, match=r"selection\.history=2.*runner\.memory_s"):
        RunnerSettings(selection={"history": 2})


# ---- through the runner, on rendered depth ------------------------------------------------------------------------


class FixedPlans:
    """A backend whose K plans are fixed (straight, left, right, ...), whatever the inputs; counts batches."""

    name = "fixed"

    def __init__(self, plans: np.ndarray):
        from viden.deploy.backends import PLANNER_INPUTS

        self.planner_inputs = PLANNER_INPUTS
        self.plans = np.asarray(plans, np.float32)
        self.batches: list[int] = []

    def encode(self, depth, target, target_seen):
        return np.zeros((len(depth), 4), np.float32), np.zeros((len(depth), 4), np.float32)

    def plan(self, inputs):
        k = inputs["noise"].shape[0]
        self.batches.append(k)
        plans = np.resize(self.plans, (k, *self.plans.shape[1:]))
        return np.zeros((k, plans.shape[1], 4), np.float32), plans


def wall_image(distance: float, half_width: float, camera: Intrinsics) -> np.ndarray:
    """z-depth of a 1 m tall wall ``distance`` ahead spanning ``half_width`` to each side; 0 (invalid) elsewhere."""
    u = np.arange(camera.width) + 0.5
    lateral = np.abs((u - camera.cx) / camera.fx * distance)
    img = np.zeros((camera.height, camera.width), np.float32)
    img[:, lateral <= half_width] = distance
    return img


def floor_image(camera: Intrinsics, height: float = 0.28) -> np.ndarray:
    """z-depth of the bare floor seen by a level camera ``height`` m up (0 above the horizon and beyond max_depth)."""
    v = np.arange(camera.height)[:, None] + 0.5
    below = v > camera.cy
    z = np.where(below, height * camera.fy / np.where(below, v - camera.cy, 1.0), 0.0)
    return np.broadcast_to(np.where(z <= camera.max_depth, z, 0.0), (camera.height, camera.width)).astype(np.float32)


def runner(
    k: int,
    monitor_on: bool = False,
    plans=None,
    memory_s: float = 0.0,
    escape_s: float = 0.0,
    memory_clear_m: float = 0.0,
    progress_s: float = 0.0,
) -> PolicyRunner:
    camera = Intrinsics.zed_mini(32, 32)
    s = RunnerSettings(
        context=0,
        image_size=(32, 32),
        camera=camera,
        candidates=k,
        monitor={"enabled": monitor_on, "escape_s": escape_s, "progress_s": progress_s},
        memory_s=memory_s,
        memory_clear_m=memory_clear_m,
        timeout_ms=1e6,
    )
    plans = np.stack([straight(32), arc(+1, 32), arc(-1, 32)]) if plans is None else plans
    return PolicyRunner(FixedPlans(plans), s)


def test_runner_with_a_wall_ahead_executes_a_side_candidate():
    r = runner(3)
    depth = wall_image(1.0, 0.3, r.settings.camera)
    out = r.step(depth, 0.0, target=np.array([3.0, 0.0]))
    assert not out.stop and out.chosen in (1, 2) and out.rejected.tolist()[0] is True
    assert out.candidates.shape == (3, 32, 3) and r.backend.batches[-1] == 3  # one batch of 3
    assert abs(out.waypoints[-1, 1]) > 0.5  # it goes around
    np.testing.assert_allclose(out.points[:, 0], 1.0, atol=1e-5)  # the scan is the wall
    side = out.chosen
    for i in range(1, 4):  # later frames keep to the side chosen first
        assert r.step(depth, 0.1 * i, target=np.array([3.0, 0.0])).chosen == side


def test_runner_stops_when_every_candidate_is_blocked():
    r = runner(3)
    out = r.step(wall_image(0.6, 3.0, r.settings.camera), 0.0, target=np.array([3.0, 0.0]))
    assert out.stop and out.reason.startswith("selection: all 3 candidates pass within 0.45 m")
    assert out.chosen is None and out.rejected.all()


def test_the_targets_own_body_is_not_an_obstacle():
    r = runner(3)
    out = r.step(wall_image(1.5, 0.3, r.settings.camera), 0.0, target=np.array([1.7, 0.0]))  # the person
    assert not out.stop and out.chosen == 0  # straight at the person, nothing rejected
    assert not out.rejected.any()


def test_runner_monitor_stops_at_a_close_wall_and_slows_near_one():
    r = runner(1, monitor_on=True, plans=straight(32)[None])
    out = r.step(wall_image(0.45, 0.5, r.settings.camera), 0.0)
    assert out.stop and out.reason.startswith("monitor:") and out.speed == 0.0
    r = runner(1, monitor_on=True, plans=straight(32)[None])
    out = r.step(wall_image(0.8, 0.5, r.settings.camera), 0.0)
    assert not out.stop and out.speed == 0.5
    np.testing.assert_allclose(out.waypoints[:, 0], 0.05 * np.arange(1, 17), atol=1e-6)


# ---- the obstacle memory and the way out of a stop -----------------------------------------------------------------

NO_DEPTH = np.zeros((32, 32), np.float32)  # every pixel invalid: nothing seen


def turned_round_a_wall(memory_s: float, dt: float = 0.1, step: float = 0.3, memory_clear_m: float = 0.0):
    """A K = 3 runner that sees a wall 1 m ahead (0.3 m to each side), then turns left by ``step`` rad a frame
    for four frames seeing nothing: the wall ends up to its right, out of the 90-degree view. Returns the runner,
    the last output and the last pose."""
    r = runner(3, memory_s=memory_s, memory_clear_m=memory_clear_m)
    r.step(wall_image(1.0, 0.3, r.settings.camera), 0.0, odom=np.zeros(3))
    for i in range(1, 5):
        pose = np.array([0.0, 0.0, step * i])
        out = r.step(NO_DEPTH, dt * i, odom=pose)
    return r, out, pose


def test_a_wall_that_has_left_the_view_still_blocks_a_candidate_through_it():
    from viden.geometry import to_body

    r, out, pose = turned_round_a_wall(memory_s=6.0)
    wall = obstacle_points_of(wall_image(1.0, 0.3, r.settings.camera), r.settings)  # as the first frame saw it
    np.testing.assert_allclose(out.points, to_body(pose, wall), atol=1e-6)  # moved into the body frame now
    assert (np.abs(np.degrees(np.arctan2(out.points[:, 1], out.points[:, 0]))) > 45).all()  # out of the view
    assert out.rejected.tolist() == [False, False, True]  # the right turn runs through the remembered wall
    _, forgetful, _ = turned_round_a_wall(memory_s=0.0)  # today's runner: the wall is forgotten
    assert len(forgetful.points) == 0 and not forgetful.rejected.any()


def test_a_remembered_point_older_than_memory_s_does_not_count():
    _, out, _ = turned_round_a_wall(memory_s=0.35)  # the wall was seen 0.4 s ago
    assert len(out.points) == 0 and not out.rejected.any()
    _, out, _ = turned_round_a_wall(memory_s=0.45)
    assert len(out.points) > 0 and out.rejected[2]


def test_an_odometry_jump_clears_the_memory():
    r = runner(3, memory_s=6.0)
    r.step(wall_image(1.0, 0.3, r.settings.camera), 0.0, odom=np.zeros(3))
    assert len(r.step(NO_DEPTH, 0.1, odom=np.array([0.05, 0.0, 0.0])).points) > 0
    out = r.step(NO_DEPTH, 0.2, odom=np.array([2.0, 0.0, 0.0]))  # a 2 m jump: a reset or a relocalisation
    assert len(out.points) == 0 and not out.rejected.any()
    _, out, _ = turned_round_a_wall(memory_s=6.0, step=0.6)  # a 0.6 rad turn in 0.1 s is a jump too
    assert len(out.points) == 0


def test_with_a_memory_points_where_the_person_was_last_seen_are_obstacles():
    """The person seen 1.2 m ahead beside a wall 1 m ahead: the wall is dropped as the person's body. Next frame the
    person is gone (walked behind it): the paper's runner drops the wall by the remembered target still, the runner
    with a memory keeps it and refuses the straight candidate."""
    wall = wall_image(1.0, 0.3, Intrinsics.zed_mini(32, 32))
    for memory_s, blocked in ((0.0, False), (6.0, True)):
        r = runner(3, memory_s=memory_s)
        seen = r.step(wall, 0.0, target=np.array([1.2, 0.0]), odom=np.zeros(3))
        assert len(seen.points) == 0 and not seen.rejected.any()  # the person's body
        gone = r.step(wall, 0.1, odom=np.zeros(3))
        assert bool(gone.rejected[0]) is blocked and (len(gone.points) > 0) is blocked


def test_a_remembered_wall_the_camera_now_sees_through_is_forgotten_with_memory_clear_m():
    """A wall 1 m ahead, then the bare floor where it stood (a person who walked off, or points that drift and noise
    put in a gap): with memory_clear_m the current frame decides inside its view and the straight way is open."""
    camera = Intrinsics.zed_mini(32, 32)
    floor = floor_image(camera)
    assert 0.45 < 0.28 * camera.fy / (31.5 - camera.cy) < 0.55  # the floor seen from 0.5 m ahead, past the wall's 1 m
    for memory_clear_m, blocked in ((0.0, True), (0.15, False)):
        r = runner(3, memory_s=6.0, memory_clear_m=memory_clear_m)
        r.step(wall_image(1.0, 0.3, camera), 0.0, odom=np.zeros(3))
        out = r.step(floor, 0.1, odom=np.zeros(3))
        assert bool(out.rejected[0]) is blocked and (len(out.points) > 0) is blocked
        assert len(r.step(NO_DEPTH, 0.2, odom=np.zeros(3)).points) == (len(out.points) if blocked else 0)  # for good
    # out of the view the memory still counts: turned round the wall's end, the floor ahead clears nothing of it
    r, _, pose = turned_round_a_wall(memory_s=6.0, memory_clear_m=0.15)
    out = r.step(floor, 0.5, odom=pose)
    wall = obstacle_points_of(wall_image(1.0, 0.3, camera), r.settings)
    assert len(out.points) == len(wall) == 10 and out.rejected.tolist() == [False, False, True]


def test_a_blocked_runner_turns_toward_open_space_for_escape_s_then_stops():
    r = runner(1, monitor_on=True, plans=straight(32)[None], escape_s=0.25)
    close = wall_image(0.45, 3.0, r.settings.camera)  # across the whole view, in the stop zone
    max_turn = r.settings.max_ang * r.settings.frame_dt
    for i in range(3):  # blocked at 0.0, 0.1 and 0.2 s: turning
        out = r.step(close, 0.1 * i, odom=np.zeros(3))
        assert out.escape and not out.stop and out.reason.startswith("escape: monitor:")
        np.testing.assert_allclose(out.waypoints[:, :2], 0.0, atol=1e-6)
        np.testing.assert_allclose(np.abs(out.waypoints[:3, 2]), max_turn * np.arange(1, 4), atol=1e-5)
    out = r.step(close, 0.3, odom=np.zeros(3))  # 0.3 s blocked >= escape_s: the stop is reported
    assert out.stop and not out.escape and "still blocked after turning toward open space for 0.25 s" in out.reason
    assert not r.step(wall_image(3.0, 0.3, r.settings.camera), 0.4, odom=np.zeros(3)).stop  # a way on again
    assert r.step(close, 0.5, odom=np.zeros(3)).escape  # a new block turns again
    jumped = r.step(close, -4.5, odom=np.zeros(3))  # the clock jumps back 5 s: that frame stops, state reset
    assert jumped.stop and "clock jumped back" in jumped.reason
    assert [r.step(close, t, odom=np.zeros(3)).escape for t in (-4.4, -4.3, -4.2, -4.1)] == [True] * 3 + [False]
    plain = runner(1, monitor_on=True, plans=straight(32)[None])  # escape_s = 0: today's monitor
    assert plain.step(close, 0.0).stop


def test_a_blocked_output_reports_the_goal_it_held():
    r = runner(1, monitor_on=True, plans=straight(32)[None], escape_s=0.25)
    close = wall_image(0.45, 3.0, r.settings.camera)
    out = r.step(close, 0.0, target=np.array([3.0, 0.0]), odom=np.zeros(3))  # the person 3 m on, past the wall
    assert out.escape and out.goal_mask == 0.0
    np.testing.assert_allclose(out.goal, [2.5, 0.0], atol=1e-6)  # the target placed at lambda = 2.5 m
    stopped = [r.step(close, 0.1 * i, target=np.array([3.0, 0.0]), odom=np.zeros(3)) for i in range(1, 4)][-1]
    assert stopped.stop and stopped.goal_mask == 0.0  # blocked for 0.3 s >= escape_s: the stop, the goal still held


def test_a_remembered_goal_without_progress_is_forgotten_after_progress_s():
    r = runner(1, monitor_on=True, plans=straight(32)[None], progress_s=1.0)
    free = wall_image(5.0, 0.3, r.settings.camera)
    assert r.step(free, 0.0, target=np.array([1.2, 0.0]), odom=np.zeros(3)).goal_mask == 0.0  # seen
    # out of view from 0.1 s, the goal is the remembered detection; the robot creeps on at 0.4 m/s, slower than
    # progress_m = 0.5 m in progress_s = 1.0 s: at 1.1 s it is 0.4 m from where it stood at 0.1 s
    outs = {i: r.step(free, i / 10, odom=np.array([0.04 * (i - 1), 0.0, 0.0])) for i in range(1, 25)}
    assert [i for i, o in outs.items() if o.forgot] == [11]
    assert all(o.goal_mask == 0.0 for i, o in outs.items() if i < 11)
    assert all(o.goal_mask == 1.0 and not o.forgot for i, o in outs.items() if i > 11)  # until seen again
    assert outs[11].goal_mask == 1.0
    assert r.step(free, 2.6, target=np.array([1.2, 0.0]), odom=np.array([1.0, 0.0, 0.0])).goal_mask == 0.0


def test_progress_resets_when_the_person_is_seen_and_a_fast_or_far_robot_is_never_checked():
    r = runner(1, monitor_on=True, plans=straight(32)[None], progress_s=1.0)
    free = wall_image(5.0, 0.3, r.settings.camera)
    for i in range(40):  # seen every 0.9 s, standing still: the check never runs 1.0 s
        seen = np.array([1.2, 0.0]) if i % 9 == 0 else None
        assert not r.step(free, 0.1 * i, target=seen, odom=np.zeros(3)).forgot
    r = runner(1, monitor_on=True, plans=straight(32)[None], progress_s=1.0)
    r.step(free, 0.0, target=np.array([1.2, 0.0]), odom=np.zeros(3))
    assert not any(r.step(free, 0.1 * i, odom=np.array([0.1 * i, 0.0, 0.0])).forgot for i in range(1, 60))
    far = runner(1, monitor_on=True, plans=straight(32)[None], progress_s=1.0)  # standing 3 m from the spot
    far.step(free, 0.0, target=np.array([3.0, 0.0]), odom=np.zeros(3))
    assert all(far.step(free, 0.1 * i, odom=np.zeros(3)).goal_mask == 0.0 for i in range(1, 60))  # beyond 1.5 m
    plain = runner(1, monitor_on=True, plans=straight(32)[None])  # progress_s = 0: no check
    plain.step(free, 0.0, target=np.array([1.2, 0.0]), odom=np.zeros(3))
    assert all(plain.step(free, 0.1 * i, odom=np.zeros(3)).goal_mask == 0.0 for i in range(1, 60))


def obstacle_points_of(depth: np.ndarray, s: RunnerSettings) -> np.ndarray:
    from viden.deploy.selection import obstacle_points

    return obstacle_points(depth, s.camera, s.camera_height, s.camera_pitch, s.selection)


def test_k1_without_monitor_is_the_plain_runner():
    r = runner(1, plans=arc(+1, 32)[None])
    out = r.step(wall_image(1.0, 0.5, r.settings.camera), 0.0)
    assert out.chosen == 0 and out.candidates is None and out.rejected is None and out.points is None
    assert r.backend.batches == [1, 1, 1]  # two warm-up plans and this one, batch 1
    np.testing.assert_allclose(out.full, arc(+1, 32), atol=1e-6)  # within the Go2's limits: unchanged


def test_exported_candidates_agree_with_eager(k4):
    policy, settings, folder = k4  # the tiny checkpoint exported with 4 candidates
    onnx = PolicyRunner.from_artifact(folder, "onnx", threads=1, seed=5)
    eager = PolicyRunner.from_policy(policy, settings, seed=5)
    rng = np.random.default_rng(0)
    for i in range(3):
        depth = rng.uniform(0.5, 9.0, (32, 32)).astype(np.float32)
        a, b = (x.step(depth, 0.1 * i, target=np.array([3.0, 0.5])) for x in (onnx, eager))
        assert a.candidates.shape == (4, 32, 3)
        np.testing.assert_allclose(a.candidates, b.candidates, atol=1e-4)
        assert not np.allclose(a.candidates[0], a.candidates[1])  # four different samples
    with pytest.raises(ValueError, match=r"export again with runner\.candidates=1"):
        PolicyRunner.from_artifact(folder, "onnx", threads=1, settings={"candidates": 1})


def test_the_artifact_records_its_obstacle_memory(k4):
    import yaml

    _, settings, folder = k4
    saved = yaml.safe_load((folder / "runner.yaml").read_text())["settings"]
    assert saved["memory_s"] == settings.memory_s == 2.0 and "history" not in saved["selection"]
    loaded = PolicyRunner.from_artifact(folder, "onnx", threads=1)
    assert loaded.settings.memory_s == 2.0 and loaded.scans.memory_s == 2.0


def _planner_inputs(settings, d: int, k: int, seed: int = 0) -> dict[str, np.ndarray]:
    """One observation (batch 1) and K noise samples, as the runner feeds the planner."""
    rng = np.random.default_rng(seed)
    f32 = np.float32
    return {
        "frame_tokens": rng.normal(size=(1, settings.context + 1, d)).astype(f32),
        "goal": np.array([[2.5, 0.4]], f32),
        "goal_mask": np.zeros(1, f32),
        "memory_features": rng.normal(size=(1, d)).astype(f32),
        "memory_target": np.array([[3.0, -0.5]], f32),
        "memory_age": np.array([0.4], f32),
        "memory_valid": np.ones(1, f32),
        "noise": rng.normal(size=(k, settings.horizon, 4)).astype(f32),
        "beta": np.array([settings.beta], f32),
    }


def test_each_of_k_candidates_is_the_plan_of_its_own_noise(k4):
    """The planner conditions once on the observation and broadcasts it: candidate i of a batch is what a batch-1
    planner gives for noise i (eager, and the ONNX graph exported for K = 4)."""
    from viden.deploy.backends import OnnxBackend
    from viden.deploy.torch_backends import TorchBackend

    policy, settings, folder = k4
    inputs = _planner_inputs(settings, policy.config.token_dim, 4)
    eager = TorchBackend.from_policy(policy, settings.num_steps)
    batch_action, batch_plan = eager.plan(inputs)
    assert batch_action.shape == (4, settings.horizon, 4) and batch_plan.shape == (4, settings.horizon, 3)
    for i in range(4):
        one_action, one_plan = eager.plan({**inputs, "noise": inputs["noise"][i : i + 1]})
        np.testing.assert_allclose(batch_action[i], one_action[0], atol=1e-5)
        np.testing.assert_allclose(batch_plan[i], one_plan[0], atol=1e-5)
    onnx = OnnxBackend(folder / "encoder.onnx", folder / "planner.onnx", threads=1)
    np.testing.assert_allclose(onnx.plan(inputs)[0], batch_action, atol=1e-4)


def test_the_runner_feeds_the_planner_one_observation_and_k_noises():
    class Shapes(FixedPlans):
        def plan(self, inputs):
            self.shapes = {name: v.shape for name, v in inputs.items()}
            return super().plan(inputs)

    r = runner(3)
    r.backend = Shapes(r.backend.plans)
    r.step(wall_image(3.0, 0.5, r.settings.camera), 0.0)
    assert r.backend.shapes["noise"] == (3, 32, 4)
    assert {name: shape[0] for name, shape in r.backend.shapes.items() if name != "noise"} == dict.fromkeys(
        ("frame_tokens", "goal", "goal_mask", "memory_features", "memory_target", "memory_age", "memory_valid", "beta"),
        1,
    )


def test_row_labels_name_the_runner_options():
    from viden.deploy.settings import runner_label

    assert runner_label({}) == "" and runner_label({"candidates": 1, "monitor": {"enabled": False}}) == ""
    assert runner_label({"candidates": 8}) == " + selection (K=8)"
    assert runner_label({"candidates": 8, "selection": {"commit_steps": 5}}) == " + selection (K=8, fallback 5)"
    medoid = {"candidates": 8, "selection": {"commit_steps": 5, "prefer": "policy"}}
    assert runner_label(medoid) == " + selection (K=8, fallback 5, the policy's medoid)"
    assert runner_label({"candidates": 8, "monitor": {"enabled": True}}) == " + selection (K=8) + monitor"
    assert (
        runner_label({"candidates": 8, "memory_s": 6.0, "monitor": {"enabled": True, "escape_s": 3.0}})
        == " + selection (K=8) + monitor (memory 6 s, escape 3 s)"
    )
    assert runner_label({"candidates": 8, "memory_s": 3.0}) == " + selection (K=8, memory 3 s)"
    options = {"candidates": 8, "memory_s": 6.0, "memory_hold_m": 0.5, "monitor": {"enabled": True, "escape_s": 3.0}}
    assert runner_label(options) == " + selection (K=8) + monitor (memory 6 s, hold 0.5 m, escape 3 s)"
    options["memory_clear_m"] = 0.15
    label = " + selection (K=8) + monitor (memory 6 s, hold 0.5 m, view-cleared 0.15 m, escape 3 s)"
    assert runner_label(options) == label
    options["monitor"]["progress_s"] = 2.0
    assert runner_label(options) == label[:-1] + ", progress 0.5 m in 2 s within 1.5 m)"
    options["monitor"].update(progress_m=0.3, progress_near=2.0)
    assert runner_label(options) == label[:-1] + ", progress 0.3 m in 2 s within 2 m)"
    selection_only = {"candidates": 8, "memory_s": 6.0, "memory_hold_m": 0.5, "memory_clear_m": 0.15}
    assert runner_label(selection_only) == " + selection (K=8, memory 6 s, hold 0.5 m, view-cleared 0.15 m)"
    gated = {"candidates": 8, "target_gate_m": 1.0}
    assert runner_label(gated) == " + selection (K=8) + target gate 1 m"
    assert runner_label({"candidates": 8, "target_gate_m": None}) == " + selection (K=8)"


def test_a_sighting_of_a_tree_in_front_of_the_person_is_not_a_goal_with_target_gate_m():
    """The person is seen 6 m ahead, then the box's depth gives a tree at (2, 0.5): with the gate the goal stays
    on the remembered person (lambda = 2.5 m along x) and the memory keeps them; without it the tree is the goal."""
    depth = floor_image(Intrinsics.zed_mini(32, 32))
    for gate, want in ((0.0, [2.0, 0.5]), (1.0, [2.5, 0.0])):
        r = runner(1)
        r = PolicyRunner(r.backend, replace(r.settings, target_gate_m=gate))
        odom = np.zeros(3)
        r.step(depth, 0.0, target=np.array([6.0, 0.0]), odom=odom)
        out = r.step(depth, 0.1, target=np.array([2.0, 0.5]), odom=odom)
        np.testing.assert_allclose(out.goal, want, atol=1e-6)
        np.testing.assert_allclose(r.memory.query(0.2, odom).target, want if not gate else [6.0, 0.0], atol=1e-6)


def test_target_gate_m_comes_from_the_checkpoint_unless_the_runner_sets_it():
    from viden.deploy.settings import runner_overrides, settings_from_config
    from viden.sim.robots import get_robot

    from .conftest import tiny_policy

    policy, config = tiny_policy(), {"data": {"target_gate_m": 1.0}}
    go2 = get_robot("go2")
    assert settings_from_config(config, policy.config, go2).target_gate_m == 1.0
    assert settings_from_config({}, policy.config, go2).target_gate_m == 0.0
    none = runner_overrides({"target_gate_m": None})
    assert none == {} and settings_from_config(config, policy.config, go2, **none).target_gate_m == 1.0
    off = runner_overrides({"target_gate_m": 0.0})
    assert settings_from_config(config, policy.config, go2, **off).target_gate_m == 0.0
    with pytest.raises(ConfigError, match="target_gate_m=-1"):
        RunnerSettings(target_gate_m=-1.0)
