"""Pinhole camera intrinsics shared by the simulator, the target extractor, the demo file and deployment.

Camera optical frame: u to the right, v down. Body frame (REP-103): x forward, y left, z up.
Pixel coordinates are continuous with the centre of pixel ``[row i, col j]`` at ``(u, v) = (j + 0.5, i + 0.5)``,
so ``from_fov``'s ``cx = W / 2`` is the exact image centre (the simulator renders with this convention).
Intrinsics calibrated with OpenCV put pixel centres on integers; the half-pixel difference (0.6 deg at the
default 96 px, 90 deg FoV) is below the detector's noise and is ignored.
A pixel (u, v) with z-depth d (metres along the optical axis = body x for a level camera) maps to the
body point x = d, y = -(u - cx) d / fx, z = -(v - cy) d / fy (relative to the camera centre).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

MAX_IMAGE_SIDE = 8192
"""Largest width or height of a camera, in pixels (an 8K frame; depth cameras give at most 2K)."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a depth camera, in pixels, plus the depth clipping range.

    Attributes:
        fx, fy: focal lengths in pixels.
        cx, cy: principal point in pixels.
        width, height: image size in pixels.
        max_depth: depth beyond this (metres) is clipped / invalid.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    max_depth: float = 10.0

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy", "max_depth"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"Intrinsics.{name} is {value!r}, expected a finite number")
            if not math.isfinite(value) or (name not in ("cx", "cy") and not value > 0):
                kind = "finite number of pixels" if name in ("cx", "cy") else "positive finite number"
                raise ValueError(f"Intrinsics.{name} is {value!r}, expected a {kind}")
            object.__setattr__(self, name, float(value))
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"Intrinsics.{name} is {value!r}, expected a whole number of pixels")
            if not 1 <= value <= MAX_IMAGE_SIDE:
                raise ValueError(f"Intrinsics.{name} is {value!r}, expected 1 to {MAX_IMAGE_SIDE} pixels")
            object.__setattr__(self, name, int(value))

    @classmethod
    def from_fov(
        cls, width: int, height: int, hfov_deg: float = 90.0, vfov_deg: float = 60.0, max_depth: float = 10.0
    ) -> Intrinsics:
        """Intrinsics with the given fields of view; pixels are not square when the aspect ratios differ.

        The default 90 x 60 degrees is the ZED Mini frame resized to the policy resolution
        (``docs/design.md#camera-model``).
        """
        fx = width / (2.0 * math.tan(math.radians(hfov_deg) / 2.0))
        fy = height / (2.0 * math.tan(math.radians(vfov_deg) / 2.0))
        return cls(fx, fy, width / 2.0, height / 2.0, int(width), int(height), float(max_depth))

    @classmethod
    def zed_mini(cls, width: int = 96, height: int = 96, max_depth: float = 10.0) -> Intrinsics:
        """The project's default camera: a ZED Mini frame resized to ``width`` x ``height``."""
        return cls.from_fov(width, height, 90.0, 60.0, max_depth)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera resized (whole frame, no crop) to ``width`` x ``height``."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy, width, height, self.max_depth)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Intrinsics:
        """Intrinsics from their dict (:meth:`to_dict`, as files store them), every field checked.

        Raises:
            ValueError: ``d`` is not a mapping, lacks a field, or holds one that is not a number (a size that is
                not a whole number, a NaN / inf focal length or centre, ...), naming the field and the value.
        """
        if not isinstance(d, dict):
            raise ValueError(f"camera intrinsics are {d!r}, expected a mapping of fx, fy, cx, cy, width, height")
        fields = ("fx", "fy", "cx", "cy", "width", "height")
        missing = [f for f in fields if f not in d]
        if missing:
            raise ValueError(f"camera intrinsics lack field(s) {missing}; got keys {sorted(map(str, d))}")
        values = {}
        for name in (*fields, "max_depth"):
            value = d.get(name, 10.0)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"Intrinsics.{name} is {value!r}, expected a number")
            if name in ("width", "height"):
                if not (math.isfinite(value) and value == int(value)):
                    raise ValueError(f"Intrinsics.{name} is {value!r}, expected a whole number of pixels")
                value = int(value)
            values[name] = float(value) if name not in ("width", "height") else value
        return cls(**values)

    def pixel_to_body(self, u: np.ndarray, v: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Body-frame points (x fwd, y left, z up), relative to the camera centre, of pixels with z-depth.

        Args:
            u, v: pixel coordinates (any matching shapes).
            depth: z-depth in metres, same shape.

        Returns:
            (..., 3) points.
        """
        depth = np.asarray(depth, dtype=np.float64)
        y = -(np.asarray(u, dtype=np.float64) - self.cx) * depth / self.fx
        z = -(np.asarray(v, dtype=np.float64) - self.cy) * depth / self.fy
        return np.stack([depth, y, z], axis=-1)

    def body_to_pixel(self, points: np.ndarray) -> np.ndarray:
        """Projects (..., 3) body-frame points (x > 0 in front) to (..., 2) pixel coordinates (u, v)."""
        p = np.asarray(points, dtype=np.float64)
        u = self.cx - self.fx * p[..., 1] / p[..., 0]
        v = self.cy - self.fy * p[..., 2] / p[..., 0]
        return np.stack([u, v], axis=-1)
