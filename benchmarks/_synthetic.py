"""Synthetic depth for the data benchmarks: a wall coming closer, a floor and a box, with noise and holes."""

from __future__ import annotations

import numpy as np


def synthetic_depth(rng: np.random.Generator, k: int, frames: int, h: int, w: int) -> np.ndarray:
    """(frames, h, w) float32 metres for demo ``k`` (the box shifts with k); 2 % invalid (0) pixels."""
    v = np.arange(h, dtype=np.float32)[:, None]
    u = np.arange(w, dtype=np.float32)[None, :]
    wall = np.linspace(8.0, 1.5, frames, dtype=np.float32)[:, None, None]
    floor = np.where(v > h / 2, 0.4 * 60.0 / np.maximum(v - h / 2, 1.0), 99.0)[None]
    box = np.where((abs(u - 40 - 5 * k) < 10) & (v > 30), 3.0, 99.0)[None]
    depth = np.minimum(np.minimum(wall, floor), box) + rng.normal(0, 0.003, (frames, h, w)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = 0.0
    return depth
