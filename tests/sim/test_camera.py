"""Depth camera: analytic depths of walls and floor, occlusion in plan and in height, noise model."""

import math

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.sim.camera import DepthCamera, DepthNoise
from viden.sim.scene import Box, Cylinder, Scene, Target
from viden.sim.world import World

FAR = (50.0, 50.0)  # the human, out of sight


def _world(*obstacles, target=FAR) -> World:
    return World(Scene("c", (0.0, 0.0, 0.0), Target(target), tuple(obstacles), bounds=(-60, -60, 60, 60)))


def _floor_depth(k: Intrinsics, height: float, pitch: float) -> np.ndarray:
    """Independent pinhole formula: ray through each pixel centre, rotated down by pitch, meets z = -height."""
    v, u = np.meshgrid(np.arange(k.height) + 0.5, np.arange(k.width) + 0.5, indexing="ij")
    ray = k.pixel_to_body(u, v, np.ones_like(u))  # (H, W, 3), optical-axis component 1
    down = math.sin(pitch) * ray[..., 0] - math.cos(pitch) * ray[..., 2]  # downward component after pitching
    with np.errstate(divide="ignore"):
        d = np.where(down > 0, height / np.where(down > 0, down, 1.0), np.inf)
    return np.where(d <= k.max_depth, d, 0.0)


@pytest.mark.parametrize("pitch", [0.0, 0.2, -0.1])
def test_floor_matches_pinhole_formula(pitch):
    k = Intrinsics.zed_mini(96, 96)
    depth = DepthCamera(k, 0.28, pitch).render(_world(), np.array([1.0, -2.0, 0.7]))
    assert depth.dtype == np.float32 and depth.shape == (96, 96)
    np.testing.assert_allclose(depth, _floor_depth(k, 0.28, pitch), rtol=1e-6, atol=1e-6)
    if pitch == 0.0:
        assert (depth[:48] == 0).all()  # above the horizon: nothing
        assert depth[95, 0] == pytest.approx(0.28 * k.fy / (95.5 - k.cy), rel=1e-6)


@pytest.mark.parametrize("d", [1.5, 4.0, 7.25])
def test_fronto_parallel_wall_has_depth_d(d):
    k = Intrinsics.zed_mini(64, 48)
    wall = Box(d + 0.05, 0.0, 0.1, 40.0, 0.0, height=3.0)  # front face at x = d
    cam = DepthCamera(k, 0.28)
    depth = cam.render(_world(wall), np.zeros(3))
    floor = _floor_depth(k, 0.28, 0.0)
    dz = -(np.arange(k.height) + 0.5 - k.cy) / k.fy
    under_top = (0.28 + d * dz <= 3.0)[:, None]  # the ray is below the wall's top when it reaches x = d
    sees_wall = ~((floor > 0) & (floor < d)) & under_top  # and no floor point in front of it
    np.testing.assert_allclose(depth[sees_wall], d, rtol=1e-6)
    np.testing.assert_allclose(depth[~sees_wall], floor[~sees_wall], rtol=1e-6)
    assert sees_wall.sum() >= k.width * 5


def test_nearer_obstacle_occludes_farther():
    k = Intrinsics.zed_mini(96, 96)
    wall = Box(6.05, 0.0, 0.1, 40.0, 0.0, height=3.0)
    post = Cylinder(3.0, 0.0, 0.3, height=3.0)
    depth = DepthCamera(k, 0.28).render(_world(wall, post), np.zeros(3))
    centre = depth[20, 47:49]  # rays just either side of the optical axis hit the post's front
    s2 = 1.0 + (0.5 / k.fx) ** 2  # ray (1, s): (x - 3)^2 + (s x)^2 = 0.3^2, z-depth = x
    front = (6.0 - math.sqrt(36.0 - 4.0 * s2 * (9.0 - 0.09))) / (2.0 * s2)
    assert centre == pytest.approx(front, rel=1e-6)
    assert depth[20, 0] == pytest.approx(6.0, rel=1e-6) and depth[20, 95] == pytest.approx(6.0, rel=1e-6)


def test_low_box_in_front_of_tall_wall_occludes_in_height():
    k = Intrinsics.zed_mini(96, 96)
    wall = Box(6.05, 0.0, 0.1, 40.0, 0.0, height=3.0)
    low = Box(2.25, 0.0, 0.5, 4.0, 0.0, height=0.5)  # front face at x = 2, top 0.5 m
    depth = DepthCamera(k, 0.28).render(_world(wall, low), np.zeros(3))
    col = depth[:, 48]
    dz = -(np.arange(96) + 0.5 - k.cy) / k.fy
    on_box = (0.28 + 2.0 * dz <= 0.5) & (0.28 + 2.0 * dz >= 0.0)  # rows whose ray meets the box's face
    np.testing.assert_allclose(col[on_box], 2.0, rtol=1e-6)
    over_box = (0.28 + 2.0 * dz > 0.5) & (0.28 + 6.0 * dz <= 3.0)  # rays over the box, under the wall's top
    np.testing.assert_allclose(col[over_box], 6.0, rtol=1e-6)
    assert on_box.sum() > 5 and over_box.sum() > 5


def test_top_face_seen_from_above_and_pitched_agrees_with_level():
    k = Intrinsics.zed_mini(48, 48)
    table = Box(3.0, 0.0, 2.0, 2.0, 0.0, height=0.4)  # near face x = 2, far face x = 4
    cam = DepthCamera(k, 1.0)
    depth = cam.render(_world(table), np.zeros(3))
    dz = -(np.arange(48) + 0.5 - k.cy) / k.fy
    col = depth[:, 24]
    top_rows = (dz < 0) & ((0.6 / -np.where(dz < 0, dz, -1)) > 2.0) & ((0.6 / -np.where(dz < 0, dz, -1)) < 4.0)
    np.testing.assert_allclose(col[top_rows], 0.6 / -dz[top_rows], rtol=1e-6)
    tilted = DepthCamera(k, 1.0, 1e-12)  # takes the per-pixel path
    np.testing.assert_allclose(tilted.render(_world(table), np.zeros(3)), depth, rtol=1e-5, atol=1e-5)


def test_level_and_per_pixel_paths_agree_on_random_scenes():
    rng = np.random.default_rng(3)
    obs = [Cylinder(*rng.uniform(-4, 4, 2), 0.3, float(rng.uniform(0.2, 2))) for _ in range(5)]
    obs += [
        Box(*rng.uniform(-4, 4, 2), 1.5, 0.5, float(rng.uniform(-3, 3)), float(rng.uniform(0.2, 2))) for _ in range(5)
    ]
    w = _world(*obs, target=(1.0, 1.0))
    k = Intrinsics.zed_mini(40, 30)
    level, general = DepthCamera(k, 0.5), DepthCamera(k, 0.5, 1e-12)
    for _ in range(10):
        pose = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-3, 3)])
        np.testing.assert_allclose(level.render(w, pose), general.render(w, pose), rtol=1e-5, atol=1e-5)


def test_noise_is_seeded_and_grows_with_square_of_distance():
    k = Intrinsics.zed_mini(96, 96)
    noise = DepthNoise(edge_dropout=0.0, far_dropout=0.0, hole_prob=0.0)
    cam = DepthCamera(k, 0.28, noise=noise)
    stds = []
    for d in (2.0, 6.0):
        w = _world(Box(d + 0.05, 0.0, 0.1, 40.0, 0.0, height=9.0))
        a = cam.render(w, np.zeros(3), np.random.default_rng(7))
        b = cam.render(w, np.zeros(3), np.random.default_rng(7))
        np.testing.assert_array_equal(a, b)
        stds.append(float((a[:40] - d).std()))
    assert stds[1] / stds[0] == pytest.approx(9.0, rel=0.15)
    assert stds[0] == pytest.approx(noise.sigma_coef * 4.0, rel=0.15)
    with pytest.raises(ValueError, match="rng"):
        cam.render(_world(), np.zeros(3))


def test_low_light_has_more_holes_and_edges_drop_out():
    k = Intrinsics.zed_mini(96, 96)
    w = _world(Cylinder(3.0, 0.0, 0.4, 2.0), Box(8.05, 0.0, 0.1, 40.0, 0.0, height=3.0))
    clean = DepthCamera(k, 0.28).render(w, np.zeros(3))
    normal = DepthCamera(k, 0.28, noise=DepthNoise()).render(w, np.zeros(3), np.random.default_rng(0))
    low = DepthCamera(k, 0.28, noise=DepthNoise.low_light()).render(w, np.zeros(3), np.random.default_rng(0))
    holes = lambda img: float(((img == 0) & (clean > 0)).mean())  # noqa: E731
    assert 0 < holes(normal) < holes(low)
    edge = np.abs(np.diff(clean[30], prepend=clean[30, 0])) > 1.0  # the post's silhouette on row 30
    assert edge.any() and (low[30][edge] == 0).mean() > 0.3
