"""Depth pre-processing for the networks: resize to the policy's image size and normalise to [0, 1].

Zeros are "no measurement" throughout. Shrinking (e.g. a 640x480 import to 96x96) averages the VALID
pixels under each output pixel (area interpolation that ignores zeros; an output pixel with no valid
input stays 0); enlarging uses nearest neighbour, so no depth is invented between surfaces. Needs only
numpy and cv2 (no training code), so a deployment runner can apply exactly the same steps.
"""

from __future__ import annotations

import cv2
import numpy as np


def resize_depth(depth: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resizes depth frames, keeping 0 = invalid.

    Args:
        depth: (N, H, W) or (H, W) float32 depth (any unit), 0 = invalid.
        size: (height, width) wanted.

    Returns:
        (N, height, width) or (height, width) float32.
    """
    depth = np.asarray(depth, dtype=np.float32)
    if depth.ndim == 2:
        return resize_depth(depth[None], size)[0]
    h, w = size
    if depth.shape[1:] == (h, w):
        return depth
    out = np.empty((depth.shape[0], h, w), np.float32)
    shrink = h <= depth.shape[1] and w <= depth.shape[2]
    for i, d in enumerate(depth):
        if shrink:
            valid = (d > 0).astype(np.float32)
            num = cv2.resize(d, (w, h), interpolation=cv2.INTER_AREA)
            den = cv2.resize(valid, (w, h), interpolation=cv2.INTER_AREA)
            out[i] = np.where(den > 1e-6, num / np.maximum(den, 1e-6), 0.0)
        else:
            out[i] = cv2.resize(d, (w, h), interpolation=cv2.INTER_NEAREST)
    return out


def normalize_depth(depth_m: np.ndarray, max_depth: float) -> np.ndarray:
    """Metres -> ``depth / max_depth`` clipped to [0, 1] (beyond ``max_depth`` -> 1, invalid stays 0). float32."""
    return np.clip(np.asarray(depth_m, dtype=np.float32) * np.float32(1.0 / max_depth), 0.0, 1.0)
