"""Training samples per second of one DataLoader worker (in-process, ``num_workers=0``), 96x96, C = 4, h = 32.

Figures: ``data.samples_per_s`` (no augmentation, depth read from the HDF5 file per sample),
``data.samples_per_s_aug`` (training augmentations on: rotation, crop, blur, masks, temporal jitter),
``data.samples_per_s_cached`` (no augmentation, all depth cached in memory) and
``data.collate_batch64_ms`` (collating 64 samples into a batch). Samples are drawn in a random order
from a synthetic demo file written to a temporary folder; sensor-like depth (floor, wall, box, noise,
holes) with the target seen 80 % of the time. Medians of several runs after a warm-up.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from _synthetic import synthetic_depth
from torch.utils.data import default_collate

from viden.camera import Intrinsics
from viden.data.augment import Augment
from viden.data.dataset import WindowDataset
from viden.data.windows import WindowConfig
from viden.demofile.demo import Demo
from viden.demofile.file import write_demos

H = W = 96
DEMOS, FRAMES, SAMPLES, REPEATS = 6, 200, 400, 5


def _demos(rng: np.random.Generator) -> list[Demo]:
    out = []
    for k in range(DEMOS):
        depth = synthetic_depth(rng, k, FRAMES, H, W)
        yaw = np.linspace(0.0, 0.5 * (k - DEMOS / 2) / DEMOS, FRAMES)
        pose = np.stack([0.08 * np.arange(FRAMES), 0.02 * np.arange(FRAMES) * np.sin(yaw), yaw], -1)
        visible = rng.random(FRAMES) < 0.8
        target = np.where(visible[:, None], np.float32([[3.0, 0.5]]), np.nan).astype(np.float32)
        out.append(Demo(f"d{k:03d}", depth, pose, target, visible, np.arange(FRAMES) / 10.0, source="bench"))
    return out


def _rate(ds: WindowDataset, order: np.ndarray) -> list[float]:
    rates = []
    for rep in range(REPEATS + 1):  # the first round is the warm-up
        start = time.perf_counter()
        for i in order[rep * SAMPLES : (rep + 1) * SAMPLES]:
            ds[int(i)]
        if rep:
            rates.append(SAMPLES / (time.perf_counter() - start))
    return rates


def run() -> dict[str, float]:
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    window = WindowConfig(context=4, spacing=1, horizon=32)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.h5"
        write_demos(path, _demos(rng), Intrinsics.zed_mini(W, H), 10.0, "bench")
        plain = WindowDataset([path], window=window, image_size=(H, W))
        aug = WindowDataset([path], window=window, image_size=(H, W), augment=Augment())
        cached = WindowDataset([path], window=window, image_size=(H, W), cache=True)
        cached.load_cache()
        order = rng.permutation(len(plain) * 4)[: (REPEATS + 1) * SAMPLES] % len(plain)
        figures = {
            "data.samples_per_s": statistics.median(_rate(plain, order)),
            "data.samples_per_s_aug": statistics.median(_rate(aug, order)),
            "data.samples_per_s_cached": statistics.median(_rate(cached, order)),
        }
        samples = [aug[int(i)] for i in order[:64]]
        times = []
        for _ in range(REPEATS + 1):
            start = time.perf_counter()
            default_collate(samples)
            times.append(time.perf_counter() - start)
        figures["data.collate_batch64_ms"] = 1000.0 * statistics.median(times[1:])
    return figures


if __name__ == "__main__":
    print(run())
