"""The simulator's person detector: the human's box from ground truth, with a real detector's flaws.

One detector labels the demonstrations (``viden.demos.synth``) and drives the closed loop (``viden.sim.env``),
with one set of parameters (``conf/detector/sim.yaml``); in both, the target s_t is then located in the depth
image from the box by :func:`viden.demos.target.target_from_box`, as on the robot.

The human is a vertical cylinder (radius r, height h; 0.5 m wide and 1.7 m tall by default). Its silhouette's
box in the image: horizontally the two tangent rays of its circle, vertically the top and the feet at the depth
of its nearest point (the nearest rim is the highest / lowest in the image). Like a person detector on the
RGB image (the paper used YOLOv5) it

- sees nothing beyond ``max_range``, behind the camera, or when less than ``min_in_view`` of the box's width
  lies in the image;
- fires on a **partly hidden** person when the upper body shows: of 9 sight lines from the camera to the upper
  body (3 across the body x 3 heights from ``upper_body`` x h to the head), at least ``min_visible`` must be
  free of obstacles. Head and shoulders over a bench count; a person behind a wall or a hedge does not;
- boxes **the visible part**: the box's bottom is the lowest visible point of the body (a person standing
  behind a bench is boxed down to the bench's top), so the box's centre lies on the person;
- misses with probability ``miss_prob`` per frame and jitters the box corners by ``jitter_px`` pixels (at an
  image width of 96; scaled with the width).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from viden.camera import Intrinsics
from viden.detection import Detection
from viden.geometry import to_body
from viden.sim.world import World

_ACROSS = np.array([-1.0, 0.0, 1.0])  # sight lines across the body, in units of 0.7 r
_HEIGHTS = np.linspace(0.0, 1.0, 11)  # shares of the height sampled for the visible extent


@dataclass(frozen=True)
class DetectorParams:
    """The simulated detector's parameters (``conf/detector/sim.yaml``; units m, pixels, probabilities).

    Attributes:
        max_range: farthest detection (m, to the person's centre).
        miss_prob: probability of missing a detectable person in a frame.
        jitter_px: std of the box-corner noise in pixels at an image width of 96 (scaled with the width).
        min_in_view: least share of the box's width that must be inside the image.
        min_visible: least share of the upper body's 9 sight lines that must be free of obstacles.
        upper_body: where the upper body starts, as a share of the person's height (0.55: the shoulders
            and the head of a 1.7 m person are the top 0.75 m).
    """

    max_range: float = 8.0
    miss_prob: float = 0.07
    jitter_px: float = 1.0
    min_in_view: float = 0.4
    min_visible: float = 0.5
    upper_body: float = 0.55

    def __post_init__(self) -> None:
        for name in ("max_range", "miss_prob", "jitter_px", "min_in_view", "min_visible", "upper_body"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"DetectorParams.{name} must be a finite number, got {v!r}")
        if self.max_range <= 0 or self.jitter_px < 0:
            raise ValueError(
                f"DetectorParams: max_range must be > 0 and jitter_px >= 0, got {self.max_range}, {self.jitter_px}"
            )
        for name in ("miss_prob", "min_in_view", "min_visible", "upper_body"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"DetectorParams.{name} must be in [0, 1], got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, d: dict | None) -> DetectorParams:
        """From a plain mapping (a config node); unknown keys are refused by name."""
        d = dict(d or {})
        unknown = sorted(set(d) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"detector: unknown field(s) {unknown}; known: {sorted(cls.__dataclass_fields__)}")
        return cls(**d)


class SimDetector:
    """Ground-truth person detector with misses, jitter, range, view and occlusion limits.

    Args:
        intrinsics: the depth camera the boxes are given in.
        params: the detector's parameters.
    """

    def __init__(self, intrinsics: Intrinsics, params: DetectorParams | None = None) -> None:
        self.intrinsics = intrinsics
        self.params = params or DetectorParams()

    def true_box(self, world: World, pose: np.ndarray, camera_height: float) -> np.ndarray | None:
        """The exact, unclipped box of the whole human seen from a level camera, or None when behind / too near.

        Args:
            world: the world at the frame's time.
            pose: (3,) camera pose (x, y, yaw) in the world.
            camera_height: optical centre above the floor (m).

        Returns:
            (4,) float64 (u_min, v_min, u_max, v_max) pixels, or None.
        """
        silhouette = self._silhouette(world, pose, camera_height)
        return None if silhouette is None else silhouette[0]

    def _silhouette(self, world: World, pose: np.ndarray, camera_height: float) -> tuple[np.ndarray, float] | None:
        """(the whole body's box, the z-depth of its nearest rim), or None (see :meth:`true_box`)."""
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
        return np.array([u_min, v_min, u_max, v_max]), z_near

    def _blocked(self, world: World, pose: np.ndarray, camera_height: float, across: np.ndarray, z: np.ndarray):
        """(len(across) * len(z),) whether the sight lines to body points (across x 0.7 r, height z) are blocked."""
        x, y, r, _ = world.circles[-1]
        eye = np.asarray(pose[:2], dtype=np.float64)
        centre = np.array([x, y])
        d = centre - eye
        n = max(float(np.hypot(*d)), 1e-9)
        side = np.array([-d[1], d[0]]) / n * (0.7 * r)
        pts = centre + np.repeat(across, len(z))[:, None] * side  # (A*Z, 2)
        return world.sight_blocked(eye, camera_height, pts, np.tile(z, len(across)))

    def visible_fraction(self, world: World, pose: np.ndarray, camera_height: float) -> float:
        """Share of the 9 sight lines to the upper body (3 across x 3 heights) that no obstacle blocks."""
        h = world.circles[-1, 3]
        z = h * np.linspace(self.params.upper_body, 0.95, 3)
        return float(1.0 - self._blocked(world, pose, camera_height, _ACROSS, z).mean())

    def visible_bottom(self, world: World, pose: np.ndarray, camera_height: float) -> float:
        """The lowest visible height (m) of the body (0 when the feet show; h when nothing does), over the same
        3 lines across the body at heights 0.1 h apart."""
        h = world.circles[-1, 3]
        z = h * _HEIGHTS
        blocked = self._blocked(world, pose, camera_height, _ACROSS, z).reshape(len(_ACROSS), len(z))
        free = ~blocked.all(axis=0)  # (Z,) some line at that height is free
        return float(z[free].min()) if free.any() else float(h)

    def sees(self, world: World, pose: np.ndarray, camera_height: float) -> bool:
        """Whether the rule detects the human in this frame, misses and jitter aside (the rule of :meth:`detect`:
        within ``max_range``, at least ``min_in_view`` of the box in the image, ``min_visible`` of the upper body's
        sight lines free)."""
        return self._seen(world, pose, camera_height) is not None

    def _seen(self, world: World, pose: np.ndarray, camera_height: float) -> tuple[np.ndarray, ...] | None:
        """(the whole box, the box clipped to the image, the nearest rim's z-depth) when the rule sees the human."""
        k, p = self.intrinsics, self.params
        x, y = world.circles[-1, :2]
        if math.hypot(x - pose[0], y - pose[1]) > p.max_range:
            return None
        silhouette = self._silhouette(world, pose, camera_height)
        if silhouette is None:
            return None
        box, z_near = silhouette
        width = box[2] - box[0]
        clipped = np.clip(box, [0, 0, 0, 0], [k.width, k.height, k.width, k.height])
        if clipped[2] - clipped[0] < max(p.min_in_view * width, 1.0) or clipped[3] - clipped[1] < 1.0:
            return None
        if self.visible_fraction(world, pose, camera_height) < p.min_visible:
            return None
        return box, clipped, z_near

    def detect(
        self, world: World, pose: np.ndarray, camera_height: float, rng: np.random.Generator
    ) -> Detection | None:
        """The detection of the human in one frame, or None.

        Args:
            world: the world at the frame's time.
            pose: (3,) camera pose in the world.
            camera_height: optical centre above the floor (m).
            rng: the detector's random generator (misses, jitter); one draw per frame whatever the outcome,
                so that one frame's outcome never shifts the next frames' noise.

        Returns:
            A :class:`Detection` (the visible part's box, clipped to the image and jittered; score = share of
            the box's width in view), or None.
        """
        k, p = self.intrinsics, self.params
        u = rng.random()
        noise = rng.normal(0.0, p.jitter_px * k.width / 96.0, 4)
        if u < p.miss_prob:
            return None
        seen = self._seen(world, pose, camera_height)
        if seen is None:
            return None
        box, clipped, z_near = seen
        width = box[2] - box[0]
        bottom = self.visible_bottom(world, pose, camera_height)
        if bottom > 0.0:  # boxed down to where the body disappears behind the obstacle
            clipped[3] = min(clipped[3], max(clipped[1] + 1.0, k.cy + k.fy * (camera_height - bottom) / z_near))
        noisy = np.clip(clipped + noise, [0, 0, 0, 0], [k.width, k.height, k.width, k.height])
        if noisy[2] - noisy[0] < 1.0 or noisy[3] - noisy[1] < 1.0:
            return None
        return Detection(box=noisy, score=float(clipped[2] - clipped[0]) / width, label="person")
