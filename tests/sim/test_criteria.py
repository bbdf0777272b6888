"""The hard level's measures (``viden.sim.criteria``) on hand-built scenes with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.sim.criteria import (
    HardLevel,
    human_in_view,
    narrow_length,
    obstacles_near,
    sharpest_turn,
    walk_shift,
    widths_across,
)
from viden.sim.detector import DetectorParams, SimDetector
from viden.sim.scene import Box, Cylinder, Scene, Target, Wall
from viden.sim.world import World


def scene(obstacles=(), human=(5.0, 0.0), path=(), start=(-4.0, 0.0, 0.0)) -> Scene:
    return Scene("s", start, Target(human, path), tuple(obstacles))


def test_sharpest_turn_of_polylines():
    assert sharpest_turn(np.array([[0.0, 0.0], [4.0, 0.0]])) == 0.0
    assert sharpest_turn(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])) == pytest.approx(90.0)
    gentle = np.array([[0.0, 0.0], [3.0, 0.0], [6.0, 1.0]])
    assert sharpest_turn(gentle) == pytest.approx(math.degrees(math.atan(1 / 3)))
    # two 40-degree turns 3 m apart: one at a time within 2 m, both within 4 m
    a = math.radians(40)
    p = np.array([[0, 0], [2, 0], [2 + 3 * math.cos(a), 3 * math.sin(a)]])
    p = np.vstack([p, p[-1] + 2 * np.array([math.cos(2 * a), math.sin(2 * a)])])
    assert sharpest_turn(p, within=2.0) == pytest.approx(40.0)
    assert sharpest_turn(p, within=4.0) == pytest.approx(80.0)
    # a U-turn reads as 180 degrees, not as a wrapped small angle
    assert sharpest_turn(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.5], [0.0, 0.5]])) == pytest.approx(180.0)


def test_width_across_a_corridor_of_two_walls():
    # two walls 0.2 m thick along x in [-1, 2], inner faces at y = +-0.6: 1.2 m between them
    walls = [Box(0.5, 0.7, 3.0, 0.2), Box(0.5, -0.7, 3.0, 0.2)]
    path = np.array([[-3.0, 0.0], [4.0, 0.0]])
    widths = widths_across(scene(walls), path, step=0.05)
    inside = np.arange(len(widths)) * 0.05 - 3.0
    assert np.allclose(widths[(inside > -0.9) & (inside < 1.9)], 1.2)
    assert np.isinf(widths[inside < -1.2]).all()
    assert narrow_length(scene(walls), path) == pytest.approx(3.0, abs=0.06)
    wide = [Box(0.5, 1.1, 3.0, 0.2), Box(0.5, -1.1, 3.0, 0.2)]  # 2.0 m apart: no corridor
    assert narrow_length(scene(wide), path) == 0.0
    # one side only, the arena's fence on the other: not a corridor (the fence does not count)
    assert narrow_length(scene([walls[0]]), path) == 0.0


def test_obstacles_near_a_path():
    trees = [Cylinder(0.0, 1.3, 0.3), Cylinder(1.0, -1.6, 0.2), Cylinder(2.0, 2.4, 0.3)]  # 1.0, 1.4, 2.1 m off
    assert obstacles_near(scene(trees), np.array([[-3.0, 0.0], [4.0, 0.0]]), near=1.5) == 2
    assert obstacles_near(scene(trees), np.array([[-3.0, 0.0], [4.0, 0.0]]), near=1.0) == 1


def test_human_in_view_by_the_detector_rule():
    assert human_in_view(scene(human=(2.0, 0.0)))
    assert not human_in_view(scene(human=(4.5, 0.0)))  # 8.5 m away: beyond the detector's 8 m
    assert not human_in_view(scene(human=(-5.0, 0.0), start=(0.0, 0.0, 0.0)))  # behind the robot
    assert not human_in_view(scene([Wall((-1.0, -1.0), (-1.0, 1.0), 0.1, 2.0)], human=(2.0, 0.0)))
    assert human_in_view(scene([Box(-1.0, 0.0, 0.4, 2.0, 0.0, 0.4)], human=(2.0, 0.0)))  # over a low hedge


def test_sees_is_detect_without_misses_and_jitter():
    k = Intrinsics.zed_mini(96, 96)
    exact = SimDetector(k, DetectorParams(miss_prob=0.0, jitter_px=0.0))
    rng = np.random.default_rng(0)
    wall = Wall((1.5, -0.4), (1.5, 0.4), 0.1, 2.0)
    for x, y in [(3.0, 0.0), (3.0, 0.3), (3.0, 2.9), (7.9, 0.0), (8.2, 0.0), (1.0, 3.0)]:
        world = World(scene([wall], human=(x, y), start=(0.0, 0.0, 0.0)))
        assert exact.sees(world, np.zeros(3), 0.28) == (exact.detect(world, np.zeros(3), 0.28, rng) is not None)


def test_walk_shift_and_the_level_verdict():
    assert walk_shift(scene(human=(1.0, 0.0), path=((1.0, 3.0), (5.0, 3.0)))) == pytest.approx(5.0)
    assert walk_shift(scene()) == 0.0
    level = HardLevel()
    figures = level.measure(scene(human=(2.0, 0.0), path=((2.0, 1.0),)))
    assert figures["path_found"] and figures["human_in_view"] and figures["obstacles_near"] == 0
    assert set(level.failures(figures)) == {
        ">= 3 obstacles within 1.5 m",
        "a turn >= 60.0 deg within 2.0 m",
        ">= 2.0 m of corridor <= 1.5 m",
        "a walk >= 2.0 m",
    }
    long_hedge = Box(0.0, 3.0, 7.0, 0.4, 0.0, 1.2)
    assert "no obstacle > 6.0 m" in level.failures(level.measure(scene([long_hedge])))
