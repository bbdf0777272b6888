"""Training augmentations (paper section II-C): depth rotation, crop-and-resize, blur, pixel masking,
and temporal jitter of the context spacing; beyond the paper, the left-right mirror of a whole sample.
Used on the training split only, never for validation or evaluation (the dataset gets ``augment=None``
there).

Per sample (one window: its context frames and memory frame), each transform fires with its own
probability. The crop (zoom and shift) and the blur are the same for every frame of the sample (a
different camera mount); the rotation angle and the masks are drawn per frame (jittery motion, dropouts).
Geometric transforms use nearest-neighbour sampling and fill uncovered pixels with 0 (invalid), so no
depth is invented by interpolation across edges. The labels are left unchanged on purpose: the policy
must follow the same trajectory when the camera shakes.

The mirror (``mirror_p``, off by default) is the exception: it flips every depth image left-right and negates
every lateral coordinate and yaw of the sample (targets, goal, memory target, label waypoints), the same task in
the mirrored world. Each obstacle then appears on both sides with the matching way round it, so the side to
pass on must be read from the depth rather than from the human's bearing alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Augment:
    """Probabilities (per sample) and magnitudes of the augmentations. ``Augment()`` is the training default.

    Attributes:
        rotate_p: probability of rotating (each frame by its own angle).
        rotate_deg: largest rotation, degrees (uniform in [-rotate_deg, rotate_deg]).
        crop_p: probability of a random crop resized back to full size.
        crop_min_scale: smallest crop side, as a fraction of the image side (0 < it <= 1).
        blur_p: probability of a Gaussian blur.
        blur_sigma: largest blur sigma, pixels (uniform in [0.3, blur_sigma]).
        rect_p: probability of masking random rectangles (set to 0 = invalid) in each frame.
        rect_count: the most rectangles per frame.
        rect_max_frac: largest rectangle side, as a fraction of the image side.
        dropout_p: probability of random pixel dropout (set to 0) in each frame.
        dropout_frac: largest fraction of pixels dropped.
        jitter_p: probability, per gap between context frames, of using spacing +1 or -1 instead
            (-1 from a spacing of 1 repeats a frame): simulated delays and irregular frame timing.
        mirror_p: probability of mirroring the whole sample left-right (:func:`mirror_sample`).
    """

    rotate_p: float = 0.5
    rotate_deg: float = 5.0
    crop_p: float = 0.5
    crop_min_scale: float = 0.85
    blur_p: float = 0.2
    blur_sigma: float = 1.0
    rect_p: float = 0.2
    rect_count: int = 2
    rect_max_frac: float = 0.25
    dropout_p: float = 0.2
    dropout_frac: float = 0.05
    jitter_p: float = 0.1
    mirror_p: float = 0.0

    def __post_init__(self):
        for name in ("rotate_p", "crop_p", "blur_p", "rect_p", "dropout_p", "jitter_p", "dropout_frac", "mirror_p"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"Augment.{name} must be a probability/fraction in [0, 1], got {v}")
        if not 0.0 < self.crop_min_scale <= 1.0:
            raise ValueError(f"Augment.crop_min_scale must be in (0, 1], got {self.crop_min_scale}")
        if not 0.0 < self.rect_max_frac <= 1.0:
            raise ValueError(f"Augment.rect_max_frac must be in (0, 1], got {self.rect_max_frac}")
        if self.rotate_deg < 0 or self.blur_sigma < 0 or self.rect_count < 0:
            raise ValueError("Augment.rotate_deg, blur_sigma and rect_count must be >= 0")

    def gaps(self, gaps: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Jitters the (C,) context gaps: each moves by +-1 with probability ``jitter_p`` (never below 0)."""
        gaps = np.asarray(gaps, dtype=np.int64)
        if self.jitter_p == 0.0 or gaps.size == 0:
            return gaps
        change = (rng.random(gaps.shape) < self.jitter_p) * rng.choice([-1, 1], gaps.shape)
        return np.maximum(gaps + change, 0)

    def depth(self, frames: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Augments one sample's frames.

        Args:
            frames: (N, H, W) float32 normalised depth in [0, 1], 0 = invalid.
            rng: the sample's random generator.

        Returns:
            (N, H, W) float32 in [0, 1], a new array.
        """
        n, h, w = frames.shape
        out = np.array(frames, dtype=np.float32, copy=True)
        scale, shift = 1.0, np.zeros(2)
        if rng.random() < self.crop_p:
            scale = 1.0 / rng.uniform(self.crop_min_scale, 1.0)
            room = (1.0 - 1.0 / scale) / 2.0 * np.array([w, h])  # the crop stays inside the image
            shift = rng.uniform(-room, room)
        angles = np.zeros(n)
        if rng.random() < self.rotate_p:
            angles = rng.uniform(-self.rotate_deg, self.rotate_deg, n)
        if scale != 1.0 or angles.any():
            center = np.array([(w - 1) / 2.0, (h - 1) / 2.0]) + shift
            for i in range(n):
                m = cv2.getRotationMatrix2D((float(center[0]), float(center[1])), float(angles[i]), scale)
                m[:, 2] -= shift  # the crop's center moves to the image's center
                out[i] = cv2.warpAffine(
                    out[i], m, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0
                )
        if rng.random() < self.blur_p:
            sigma = rng.uniform(min(0.3, self.blur_sigma), self.blur_sigma)
            for i in range(n):  # normalised convolution: holes neither spread nor darken their neighbours
                valid = (out[i] > 0).astype(np.float32)
                num = cv2.GaussianBlur(out[i], (0, 0), sigma)
                den = cv2.GaussianBlur(valid, (0, 0), sigma)
                out[i] = np.where(valid > 0, num / np.maximum(den, 1e-6), 0.0)
        if self.rect_count and rng.random() < self.rect_p:
            for i in range(n):
                for _ in range(rng.integers(1, self.rect_count + 1)):
                    rh = rng.integers(1, max(2, int(self.rect_max_frac * h) + 1))
                    rw = rng.integers(1, max(2, int(self.rect_max_frac * w) + 1))
                    y0, x0 = rng.integers(0, h - rh + 1), rng.integers(0, w - rw + 1)
                    out[i, y0 : y0 + rh, x0 : x0 + rw] = 0.0
        if rng.random() < self.dropout_p:
            out[rng.random(out.shape, dtype=np.float32) < rng.uniform(0.0, self.dropout_frac)] = 0.0
        return np.clip(out, 0.0, 1.0, out=out)


def mirror_sample(sample: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The left-right mirror of one sample (numpy arrays under :mod:`viden.keys` names, no batch axis).

    Depth images (``depth`` (..., H, W), ``memory_depth``) and the obstacle raster (``scan_raster``, columns across
    y) are flipped along their last axis; the y coordinate of ``target`` (N, 2), ``goal`` (2,), ``memory_target``
    (2,) and ``search`` (2,) and the y and yaw of ``waypoints`` (h, 3) are negated
    (REP-103 body frames: x forward, y left). Other entries are returned as they are. New arrays; the
    input is not modified.
    """
    from viden import keys

    out = dict(sample)
    for k in (keys.DEPTH, keys.MEMORY_DEPTH, keys.SCAN_RASTER):  # (the raster's columns run across y, symmetric)
        if k in out:
            out[k] = np.ascontiguousarray(out[k][..., ::-1])
    for k in (keys.TARGET, keys.GOAL, keys.MEMORY_TARGET, keys.SEARCH):
        if k in out:
            a = np.array(out[k], copy=True)
            a[..., 1] = -a[..., 1]
            out[k] = a
    if keys.WAYPOINTS in out:
        wp = np.array(out[keys.WAYPOINTS], copy=True)
        wp[..., 1:3] = -wp[..., 1:3]
        out[keys.WAYPOINTS] = wp
    return out
