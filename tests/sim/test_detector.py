"""The simulated detector: exact boxes, range / view / occlusion limits, misses, and s_t from box + depth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.demos.target import target_from_box
from viden.sim.camera import DepthCamera, DepthNoise
from viden.sim.detector import DetectorParams, SimDetector
from viden.sim.scene import Box, Cylinder, Scene, Target, Wall
from viden.sim.world import World

K = Intrinsics.zed_mini(48, 48)


def world_with_human(x: float, y: float, obstacles=()) -> World:
    return World(Scene(name="det", robot_start=(0, 0, 0), target=Target(start=(x, y)), obstacles=obstacles))


def test_box_of_a_human_straight_ahead():
    w, det = world_with_human(4.0, 0.0), SimDetector(K)
    box = det.true_box(w, np.zeros(3), camera_height=0.4)
    half = K.fx * math.tan(math.asin(0.25 / 4.0))  # tangent rays of the 0.25 m body
    assert np.allclose([box[0], box[2]], [K.cx - half, K.cx + half])
    assert math.isclose(box[1], K.cy - K.fy * (1.7 - 0.4) / 3.75)  # top at the nearest rim's depth
    assert math.isclose(box[3], K.cy + K.fy * 0.4 / 3.75)  # feet


def test_no_detection_behind_far_out_of_view_or_occluded():
    rng = np.random.default_rng(0)
    det = SimDetector(K, DetectorParams(miss_prob=0.0))
    assert det.detect(world_with_human(3.0, 0.0), np.zeros(3), 0.4, rng) is not None
    assert det.detect(world_with_human(-3.0, 0.0), np.zeros(3), 0.4, rng) is None  # behind
    assert det.detect(world_with_human(9.0, 0.0), np.zeros(3), 0.4, rng) is None  # beyond 8 m
    assert det.detect(world_with_human(1.0, 3.0), np.zeros(3), 0.4, rng) is None  # outside the 90 deg FoV
    wall = Wall((1.5, -1.0), (1.5, 1.0), 0.1, 2.0)
    assert det.detect(world_with_human(3.0, 0.0, [wall]), np.zeros(3), 0.4, rng) is None


def test_miss_rate_and_jitter():
    rng = np.random.default_rng(1)
    det = SimDetector(K, DetectorParams(miss_prob=0.1, jitter_px=1.0))
    w = world_with_human(3.0, 0.5)
    exact = np.clip(det.true_box(w, np.zeros(3), 0.4), 0, [K.width, K.height] * 2)
    hits = [det.detect(w, np.zeros(3), 0.4, rng) for _ in range(2000)]
    boxes = np.array([h.box for h in hits if h is not None])
    assert abs(1.0 - len(boxes) / len(hits) - 0.1) < 0.025
    err = boxes - exact
    inside = (exact > 0) & (exact < [K.width, K.height] * 2)  # edges clipped at the border are one-sided
    assert np.all(np.abs(np.median(err[:, inside], axis=0)) < 0.1)
    assert np.allclose(err[:, inside].std(axis=0), 1.0 * K.width / 96, rtol=0.15)


@pytest.mark.parametrize("x,y", [(2.0, 0.0), (4.0, 1.0), (5.5, -1.5)])
def test_target_from_simulated_box_and_noisy_depth(x, y):
    rng = np.random.default_rng(2)
    w = world_with_human(x, y)
    k = Intrinsics.zed_mini(96, 96)  # at 48 px a person 6 m away is 2 px wide: too few depths for a target
    cam = DepthCamera(k, 0.4, 0.0, DepthNoise())
    det = SimDetector(k, DetectorParams(miss_prob=0.0))
    d = math.hypot(x, y)
    near = np.array([x, y]) * (1 - 0.25 / d)  # the body's nearest surface point
    errs = []
    for _ in range(20):
        depth = cam.render(w, np.zeros(3), rng)
        est = target_from_box(det.detect(w, np.zeros(3), 0.4, rng).box, depth, k)
        errs.append(np.hypot(*(est.position - near)))
    assert np.median(errs) < 0.15


def test_head_and_shoulders_over_a_bench_are_detected_and_boxed_down_to_it():
    """A 0.6 m bench halfway hides the legs from a 0.28 m camera but not the upper body: the box ends at the bench."""
    rng = np.random.default_rng(3)
    k = Intrinsics.zed_mini(96, 96)
    det = SimDetector(k, DetectorParams(miss_prob=0.0, jitter_px=0.0))
    bench = Box(2.0, 0.0, 0.5, 1.6, 0.0, 0.6)
    w = world_with_human(4.0, 0.0, [bench])
    # the lowest row of upper-body sight lines (0.55 h = 0.935 m at x = 4) meets the bench's near face
    # (x = 1.75 m) at 0.28 + 0.655 * 1.75 / 4 = 0.567 m < 0.6 m; the two rows above pass over it
    assert det.visible_fraction(w, np.zeros(3), 0.28) == pytest.approx(2 / 3)
    # the centre line's lowest visible point: a sight line clears the near edge (1.75 m, 0.6 m) when it reaches
    # x = 4 at 0.28 + 0.32 * 4 / 1.75 = 1.011 m or higher; of the heights sampled 0.1 h apart, 0.6 h = 1.02 m
    assert det.visible_bottom(w, np.zeros(3), 0.28) == pytest.approx(0.6 * 1.7)
    box = det.detect(w, np.zeros(3), 0.28, rng).box
    z_near = 3.75
    assert box[3] == pytest.approx(k.cy + k.fy * (0.28 - 0.6 * 1.7) / z_near, abs=1e-4)
    assert box[1] == pytest.approx(k.cy - k.fy * (1.7 - 0.28) / z_near, abs=1e-4)
    # the target is located on the person, not on the nearer bench
    cam = DepthCamera(k, 0.28, 0.0, None)
    est = target_from_box(box, cam.render(w, np.zeros(3)), k)
    assert est.position[0] == pytest.approx(3.75, abs=0.05) and abs(est.position[1]) < 0.05


def test_a_tree_trunk_in_front_does_not_hide_the_person_but_a_hedge_does():
    det = SimDetector(K, DetectorParams(miss_prob=0.0))
    rng = np.random.default_rng(4)
    trunk = Cylinder(3.0, 0.0, 0.1, 4.0)  # blocks the centre column (the side lines pass 0.13 m off it)
    assert det.visible_fraction(world_with_human(4.0, 0.0, [trunk]), np.zeros(3), 0.28) == pytest.approx(6 / 9)
    assert det.detect(world_with_human(4.0, 0.0, [trunk]), np.zeros(3), 0.28, rng) is not None
    hedge = Box(2.0, 0.0, 0.4, 4.0, 0.0, 1.2)  # from 0.28 m the head's line meets it at 0.28 + 1.335 * 1.8 / 4 m
    assert det.visible_fraction(world_with_human(4.0, 0.0, [hedge]), np.zeros(3), 0.28) == 0.0
    assert det.detect(world_with_human(4.0, 0.0, [hedge]), np.zeros(3), 0.28, rng) is None


def test_detector_params_are_validated_by_name():
    with pytest.raises(ValueError, match="miss_prob"):
        DetectorParams(miss_prob=1.5)
    with pytest.raises(ValueError, match=r"unknown field.*'range'"):
        DetectorParams.from_dict({"range": 3.0})
