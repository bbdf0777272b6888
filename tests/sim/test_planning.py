"""Privileged planner: finds gaps that fit the footprint, refuses those that do not."""

import itertools

import numpy as np

from viden.sim.planning import path_length, plan_path, resample_path, segment_free, smooth_path
from viden.sim.scene import Box, Scene, Target
from viden.sim.world import World


def _fence(gap: float) -> World:
    """A fence across the arena at x = 0 with one gap of width ``gap`` centred at y = 2."""
    lo, hi = 2.0 - gap / 2, 2.0 + gap / 2
    walls = (Box(0.0, (-5.0 + lo) / 2, 0.2, lo + 5.0), Box(0.0, (hi + 5.0) / 2, 0.2, 5.0 - hi))
    return World(Scene("f", (-4.0, 0.0, 0.0), Target((4.0, 0.0)), walls, bounds=(-5, -5, 5, 5)))


def test_path_goes_through_the_gap():
    w = _fence(1.2)
    path = plan_path(w, np.array([-4.0, 0.0]), np.array([4.0, 0.0]), 0.35, goal_tolerance=1.0)
    assert path is not None
    assert np.allclose(path[0], [-4, 0])
    assert np.hypot(*(path[-1] - [4.0, 0.0])) <= 1.0
    crossing = path[np.argmin(np.abs(path[:, 0]))]
    assert abs(crossing[1] - 2.0) < 0.3
    assert np.all(w.clearance(path) > 0.35)
    smooth = smooth_path(w, path, 0.35)
    assert len(smooth) < len(path) and np.allclose(smooth[[0, -1]], path[[0, -1]])
    assert all(segment_free(w, a, b, 0.35) for a, b in itertools.pairwise(smooth))
    assert path_length(smooth) <= path_length(path)


def test_gap_too_narrow_for_the_footprint():
    w = _fence(0.6)
    assert plan_path(w, np.array([-4.0, 0.0]), np.array([4.0, 0.0]), 0.35, goal_tolerance=1.0) is None
    assert plan_path(w, np.array([-4.0, 0.0]), np.array([4.0, 0.0]), 0.2, goal_tolerance=1.0) is not None


def test_start_in_collision_gives_none():
    w = _fence(1.2)
    assert plan_path(w, np.array([0.0, -2.0]), np.array([4.0, 0.0]), 0.35) is None


def test_exact_goal_without_tolerance():
    w = _fence(1.2)
    path = plan_path(w, np.array([-4.0, 0.0]), np.array([3.0, -1.0]), 0.35, include_target=False)
    assert np.allclose(path[-1], [3.0, -1.0])


def test_resample_path_spacing():
    pts = resample_path(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 0.3)
    assert len(pts) == 8  # arc lengths 0, 0.3, ..., 1.8, then the end at 2.0
    np.testing.assert_allclose(pts[[0, 3, 4, -2, -1]], [[0, 0], [0.9, 0], [1, 0.2], [1, 0.8], [1, 1]], atol=1e-12)
