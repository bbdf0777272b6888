"""World geometry: signed distances, the collision boundary, occupancy, moving parts."""

import math

import numpy as np
import pytest

from viden.sim.scene import Box, Cylinder, MovingObstacle, Scene, Target, Wall
from viden.sim.world import World


def _world(*obstacles, target=(9.0, 9.0), **kw) -> World:
    return World(Scene("w", (0.0, 0.0, 0.0), Target(target), tuple(obstacles), bounds=(-10, -10, 10, 10), **kw))


def test_clearance_known_answers():
    w = _world(Cylinder(2.0, 0.0, 0.5), Box(0.0, 3.0, 2.0, 1.0, 0.0), Wall((-3.0, -2.0), (-3.0, 2.0), 0.2))
    assert w.clearance(np.array([0.0, 0.0]), include_target=False) == pytest.approx(1.5)  # cylinder
    assert w.clearance(np.array([0.0, 1.5])) == pytest.approx(1.0)  # box face at y = 2.5... min with cylinder
    assert w.clearance(np.array([-2.5, 0.0])) == pytest.approx(0.4)  # wall face at x = -2.9
    assert w.clearance(np.array([2.0, 0.0])) == pytest.approx(-0.5)  # inside the cylinder
    pts = np.array([[[0.0, 0.0], [2.0, 2.0]]])
    assert w.clearance(pts).shape == (1, 2)


def test_oriented_box_corner():
    w = _world(Box(0.0, 0.0, 2.0, 2.0, math.pi / 4))
    # rotated 45 deg: a corner points along +x at distance sqrt(2)
    assert w.clearance(np.array([3.0, 0.0])) == pytest.approx(3.0 - math.sqrt(2))


def test_collision_boundary_is_footprint_radius():
    w = _world(Cylinder(0.0, 0.0, 0.5))
    r = 0.35
    assert w.collides(np.array([0.85, 0.0]), r)  # exactly at the radius: touching = collision
    assert not w.collides(np.array([0.85 + 1e-9, 0.0]), r)
    assert w.collides(np.array([0.85 - 1e-9, 0.0]), r)


def test_human_is_an_obstacle_unless_excluded():
    w = _world(target=(1.0, 0.0))
    assert w.collides(np.array([0.0, 0.0]), 0.75)
    assert not w.collides(np.array([0.0, 0.0]), 0.75, include_target=False)


def test_occupancy_raster():
    w = _world(Cylinder(0.0, 0.0, 1.0))
    grid, origin = w.occupancy(resolution=0.5, inflate=0.0, include_target=False, bounds=(-2, -2, 2, 2))
    assert grid.shape == (8, 8) and np.allclose(origin, [-2, -2])
    # cell (i, j) centre = origin + (j + .5, i + .5) * res; centres at +-0.25, +-0.75 inside the unit circle
    assert grid[3:5, 3:5].all() and not grid[0, 0]
    inflated, _ = w.occupancy(resolution=0.5, inflate=0.5, include_target=False, bounds=(-2, -2, 2, 2))
    assert inflated.sum() > grid.sum()


def test_moving_obstacle_and_walking_human():
    box = Box(0.0, 2.0, 0.6, 0.6)
    w = World(
        Scene(
            "m",
            (0, 0, 0),
            Target((5.0, 0.0), path=((5.0, 3.0),), speed=1.0, start_time=2.0),
            moving_obstacles=(MovingObstacle(box, 1.0, (0.0, -0.5), 2.0),),
        )
    )
    w.step(0.5)
    assert np.allclose(w.boxes[0, :2], [0, 2]) and np.allclose(w.target_xy, [5, 0])
    w.step(2.0)
    assert np.allclose(w.boxes[0, :2], [0, 1.5])
    w.step(10.0)
    assert np.allclose(w.boxes[0, :2], [0, 1.0])  # stops after its duration
    assert np.allclose(w.target_xy, [5, 3])  # walked its path and stays at the end
    w.step(3.5)
    assert np.allclose(w.target_xy, [5, 1.5])


def test_occlusion_respects_height():
    w = _world(Box(2.0, 0.0, 0.4, 2.0, 0.0, height=0.4), target=(5.0, 0.0))
    assert not w.occluded(np.zeros(2), 0.5, np.array([5.0, 0.0]), 1.2)  # looks over a low box
    w = _world(Box(2.0, 0.0, 0.4, 2.0, 0.0, height=2.0), target=(5.0, 0.0))
    assert w.occluded(np.zeros(2), 0.5, np.array([5.0, 0.0]), 1.2)
