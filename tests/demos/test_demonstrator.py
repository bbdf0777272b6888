"""The hand-held demonstrator: collision-free, person-like, ends in front of the human facing it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viden.demos.demonstrator import Demonstrator, Walk
from viden.geometry import wrap_angle
from viden.sim.scene import Box, Cylinder, Scene, Target, Wall
from viden.sim.world import World

CARRIER = 0.2  # the camera carrier's footprint radius


def scene(target: Target) -> Scene:
    obstacles = (
        Wall((0.0, -3.0), (0.0, 2.0), 0.2, 2.0),
        Cylinder(-3.0, 2.0, 0.4, 3.0),
        Box(3.0, -2.0, 1.5, 0.5, 0.4, 0.6),
    )
    return Scene(name="demo_test", robot_start=(-4.0, 0.0, 0.0), target=target, obstacles=obstacles)


def assert_collision_free(world: World, walk: Walk) -> None:
    for t, xy in zip(walk.stamp, walk.pose[:, :2]):
        world.step(float(t))
        assert world.clearance(xy) > CARRIER, f"collision at t={t:.1f} s, {xy}"


def assert_person_like(walk: Walk) -> None:
    dt = np.diff(walk.stamp)
    speed = np.hypot(*np.diff(walk.pose[:, :2], axis=0).T) / dt
    assert speed.max() <= 1.4 + 1e-6
    accel = np.abs(np.diff(speed) / dt[1:])  # from chords, which cut a hairpin turn a little short
    assert np.percentile(accel, 99) <= 1.0 + 1e-6 and accel.max() <= 1.5
    assert walk.height.min() >= 0.3 and walk.height.max() <= 0.5
    assert np.ptp(walk.height) > 0.002  # the hand is not a tripod
    assert np.allclose(dt, 0.1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_walk_to_static_human(seed):
    world = World(scene(Target(start=(3.5, 1.0))))
    walk = Demonstrator().walk_to_target(world, np.random.default_rng(seed), start=np.array([-4.0, 0.0, 0.0]))
    assert walk is not None and walk.task == "target"
    assert_collision_free(world, walk)
    assert_person_like(walk)
    end, human = walk.pose[-1], walk.human[-1]
    assert 0.7 <= math.hypot(*(human - end[:2])) <= 1.0  # stops ~0.8-1.0 m from the human
    bearing = math.atan2(human[1] - end[1], human[0] - end[0])
    assert abs(wrap_angle(bearing - end[2])) < math.radians(20)  # faces it (hand jitter included)
    # the route had to go around the wall (x = 0 from y = -3 to 2): the walk passes north of it
    crossing = walk.pose[np.argmin(np.abs(walk.pose[:, 0])), :2]
    assert crossing[1] > 2.0


def test_walk_replans_towards_a_walking_human():
    target = Target(start=(3.5, 1.0), path=((3.5, -1.5), (1.5, -1.5)), speed=0.6, start_time=3.0)
    world = World(scene(target))
    walk = Demonstrator().walk_to_target(world, np.random.default_rng(3), start=np.array([-4.0, 0.0, 0.0]))
    assert walk is not None
    assert len(walk.routes) > 1  # replanned as the human walked
    assert np.allclose(walk.human[-1], [1.5, -1.5])
    assert math.hypot(*(walk.human[-1] - walk.pose[-1, :2])) <= 1.0
    assert_collision_free(world, walk)
    assert_person_like(walk)


def test_chosen_starts_give_demos_of_about_8_to_20_s():
    world = World(scene(Target(start=(3.5, 1.0))))
    walks = [Demonstrator().walk_to_target(world, np.random.default_rng(seed)) for seed in range(6)]
    assert all(w is not None for w in walks)
    durations = [w.stamp[-1] for w in walks]
    assert 8.0 <= np.median(durations) <= 20.0 and max(durations) <= 40.0
    for w in walks:
        assert_collision_free(world, w)
        assert math.hypot(*(w.human[-1] - w.pose[-1, :2])) <= 1.0


def test_wander_without_human():
    world = World(scene(Target(start=(500.0, 500.0))))
    walk = Demonstrator().wander(world, np.random.default_rng(5), n_legs=3)
    assert walk is not None and walk.task == "explore"
    assert np.isnan(walk.human).all()
    assert len(walk.routes) >= 2
    assert_collision_free(world, walk)
    assert_person_like(walk)
    assert np.hypot(*(walk.pose[-1, :2] - walk.routes[-1][-1])) < 0.05  # reached its last goal point


def _bearing_to_human(walk: Walk) -> np.ndarray:
    """(T,) |angle| of the human seen from the camera's heading, radians."""
    d = walk.human - walk.pose[:, :2]
    return np.abs(wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - walk.pose[:, 2]))


def test_walks_can_start_facing_the_human_and_keep_it_in_view():
    from viden.demos.demonstrator import WalkerParams

    world = World(scene(Target(start=(3.5, 1.0))))
    along = WalkerParams(face_human_prob=0.0, watch_human=0.0, start_yaw_std_deg=0.0)
    facing = WalkerParams(face_human_prob=1.0, watch_human=0.0, start_yaw_std_deg=0.0)
    watching = WalkerParams(face_human_prob=1.0, watch_human=0.5, watch_max_deg=30.0, start_yaw_std_deg=0.0)
    walks = {name: [Demonstrator(p).walk_to_target(world, np.random.default_rng(s)) for s in range(4)]
             for name, p in (("along", along), ("facing", facing), ("watching", watching))}  # fmt: skip
    for w in walks["facing"] + walks["watching"]:
        assert _bearing_to_human(w)[0] < math.radians(8)  # the first frame looks at the human (hand jitter 2 deg)
        assert_collision_free(world, w)
        assert_person_like(w)
    # the same starts and routes (same seeds); the route-facing starts look elsewhere
    assert max(_bearing_to_human(w)[0] for w in walks["along"]) > math.radians(20)
    # keeping the human in view: a smaller mean bearing over the walk than looking along the route
    mean = {k: np.mean([_bearing_to_human(w).mean() for w in v]) for k, v in walks.items()}
    assert mean["watching"] < 0.8 * mean["facing"]


def test_watching_never_turns_the_camera_more_than_its_limit_off_the_way():
    from viden.demos.demonstrator import WalkerParams

    world = World(scene(Target(start=(3.5, 1.0))))
    p = WalkerParams(face_human_prob=0.0, watch_human=1.0, watch_max_deg=10.0, yaw_jitter_deg=0.0)
    walk = Demonstrator(p).walk_to_target(world, np.random.default_rng(1), start=np.array([-4.0, 0.0, 0.0]))
    far = np.hypot(*(walk.human - walk.pose[:, :2]).T) > p.face_distance + 0.5
    step = np.diff(walk.pose[:, :2], axis=0)
    moving = np.hypot(*step.T) > 0.05  # cruising, where the heading has settled
    travel = np.arctan2(step[:, 1], step[:, 0])
    off = np.abs(wrap_angle(walk.pose[1:, 2] - travel))[far[1:] & moving]
    assert len(off) > 20 and np.percentile(off, 90) < math.radians(10.0 + 8.0)  # + lag of the heading


@pytest.mark.parametrize(
    "field, value",
    [("face_human_prob", 1.5), ("watch_human", -0.1), ("watch_max_deg", 120.0), ("start_yaw_std_deg", -1.0)],
)
def test_bad_walker_params_are_refused_by_name(field, value):
    from viden.demos.demonstrator import WalkerParams

    with pytest.raises(ValueError, match=rf"WalkerParams\.{field} .*{value}"):
        WalkerParams(**{field: value})
