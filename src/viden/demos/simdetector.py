"""A simulated person detector: the human's box from the simulator's ground truth, with a detector's flaws.

The human is a vertical cylinder (radius r, height h; 0.5 m wide and 1.7 m tall by default). Its box in the
depth image is the projection of its silhouette: horizontally the two tangent rays of its circle, vertically
the feet and the top at the depth of its nearest point (the nearest rim is the highest / lowest in the
image). Then, like a real detector (the paper used YOLOv5 on the RGB image):

- no detection beyond ``max_range`` (a person too small to detect), behind the camera, when less than
  ``min_in_view`` of the box's width lies in the image, or when most of the body is occluded (lines of sight
  from the camera to ``3 x 3`` points on the body, checked with ``World.occluded``);
- random misses with probability ``miss_prob`` per frame;
- box corners jittered by Gaussian noise of ``jitter_px`` pixels (at 96 px image width; scaled with width).

The recorded target s_t is then extracted from the box and the noisy depth image by
:func:`viden.demos.target.target_from_box`, exactly as on real data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from viden.camera import Intrinsics
from viden.demos.detect import Detection
from viden.geometry import to_body
from viden.sim.world import World


@dataclass(frozen=True)
class SimDetector:
    """Ground-truth person detector with misses, jitter, range, view and occlusion limits.

    Attributes:
        intrinsics: the depth camera the boxes are given in.
        max_range: farthest detection (m, to the person's centre).
        miss_prob: probability of missing a detectable person in a frame.
        jitter_px: std of the box-corner noise in pixels at an image width of 96 (scaled with the width).
        min_in_view: least share of the box's width that must be inside the image.
        min_unoccluded: least share of the body's sight lines that must be free.
    """

    intrinsics: Intrinsics
    max_range: float = 8.0
    miss_prob: float = 0.07
    jitter_px: float = 1.0
    min_in_view: float = 0.4
    min_unoccluded: float = 0.5

    def true_box(self, world: World, pose: np.ndarray, camera_height: float) -> np.ndarray | None:
        """The exact, unclipped box of the human seen from a level camera, or None when behind / too near.

        Args:
            world: the world at the frame's time.
            pose: (3,) camera pose (x, y, yaw) in the world.
            camera_height: optical centre above the floor (m).

        Returns:
            (4,) float64 (u_min, v_min, u_max, v_max) pixels, or None.
        """
        k = self.intrinsics
        x, y, r, h = world.circles[-1]
        bx, by = to_body(np.asarray(pose, dtype=np.float64), np.array([x, y]))
        dist = math.hypot(bx, by)
        if dist <= r + 0.05:
            return None
        bearing, half = math.atan2(by, bx), math.asin(r / dist)
        left, right = bearing + half, bearing - half  # tangent rays (y left = positive angle)
        if not (-math.pi / 2 + 1e-3 < right and left < math.pi / 2 - 1e-3):
            return None  # a tangent at or behind the image plane
        u_min, u_max = k.cx - k.fx * math.tan(left), k.cx - k.fx * math.tan(right)
        z_near = (dist - r) * math.cos(bearing)  # z-depth of the nearest rim
        if z_near <= 0.05:
            return None
        v_min = k.cy - k.fy * (h - camera_height) / z_near
        v_max = k.cy + k.fy * camera_height / z_near
        return np.array([u_min, v_min, u_max, v_max])

    def visible_fraction(self, world: World, pose: np.ndarray, camera_height: float) -> float:
        """Share of 9 sight lines (3 across the body x 3 heights) that no obstacle blocks."""
        x, y, r, h = world.circles[-1]
        eye = np.asarray(pose[:2], dtype=np.float64)
        centre = np.array([x, y])
        d = centre - eye
        n = float(np.hypot(*d))
        if n < 1e-9:
            return 1.0
        side = np.array([-d[1], d[0]]) / n * (0.7 * r)
        free = [
            not world.occluded(eye, camera_height, centre + a * side, z)
            for a in (-1.0, 0.0, 1.0)
            for z in (0.15 * h, 0.5 * h, 0.85 * h)
        ]
        return float(np.mean(free))

    def detect(
        self, world: World, pose: np.ndarray, camera_height: float, rng: np.random.Generator
    ) -> Detection | None:
        """The detection of the human in one frame, or None.

        Args:
            world: the world at the frame's time.
            pose: (3,) camera pose in the world.
            camera_height: optical centre above the floor (m).
            rng: the detector's random generator (misses, jitter).

        Returns:
            A :class:`Detection` (box clipped to the image and jittered; score = share of the box in view), or None.
        """
        k = self.intrinsics
        u = rng.random()  # drawn every frame so that one frame's outcome never shifts the next frames' noise
        noise = rng.normal(0.0, self.jitter_px * k.width / 96.0, 4)
        x, y = world.circles[-1, :2]
        if math.hypot(x - pose[0], y - pose[1]) > self.max_range or u < self.miss_prob:
            return None
        box = self.true_box(world, pose, camera_height)
        if box is None:
            return None
        width = box[2] - box[0]
        clipped = np.clip(box, [0, 0, 0, 0], [k.width, k.height, k.width, k.height])
        if clipped[2] - clipped[0] < max(self.min_in_view * width, 1.0) or clipped[3] - clipped[1] < 1.0:
            return None
        if self.visible_fraction(world, pose, camera_height) < self.min_unoccluded:
            return None
        noisy = clipped + noise
        noisy = np.clip(noisy, [0, 0, 0, 0], [k.width, k.height, k.width, k.height])
        if noisy[2] - noisy[0] < 1.0 or noisy[3] - noisy[1] < 1.0:
            return None
        return Detection(box=noisy, score=float(clipped[2] - clipped[0]) / width, label="person")
