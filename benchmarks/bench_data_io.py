"""Demo-file I/O: frame writes and random single-frame depth reads (what a training DataLoader does), 96x96.

Figures: ``data.write_frames_per_s`` (DemoWriter.add of whole demos, compression included),
``data.read_frames_per_s`` (DemoFile.depth_frames of one random frame of a random demo at a time),
``data.file_kib_per_frame`` (file size / frames). Depth is sensor-like: a floor ramp, a wall and a box,
with 3 mm noise and 2 % holes, so compression is not flattered by a constant image.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from _synthetic import synthetic_depth

from viden.camera import Intrinsics
from viden.demofile.demo import Demo
from viden.demofile.file import DemoFile, DemoWriter

H = W = 96
DEMOS, FRAMES, READS, REPEATS = 8, 250, 2000, 3


def _demos(rng: np.random.Generator) -> list[Demo]:
    out = []
    for k in range(DEMOS):
        depth = synthetic_depth(rng, k, FRAMES, H, W)
        t = np.arange(FRAMES) / 10.0
        pose = np.stack([0.1 * np.arange(FRAMES), np.zeros(FRAMES), np.zeros(FRAMES)], -1)
        target = np.tile(np.float32([[3.0, 0.5]]), (FRAMES, 1))
        out.append(Demo(f"d{k:03d}", depth, pose, target, np.ones(FRAMES, bool), t, source="bench"))
    return out


def run() -> dict[str, float]:
    rng = np.random.default_rng(0)
    camera = Intrinsics.zed_mini(W, H)
    demos = _demos(rng)
    writes, reads = [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.h5"
        for rep in range(REPEATS + 1):  # the first round is the warm-up
            start = time.perf_counter()
            with DemoWriter(path, camera, 10.0, "bench") as w:
                for d in demos:
                    w.add(d)
            if rep:
                writes.append(DEMOS * FRAMES / (time.perf_counter() - start))
        size = path.stat().st_size
        with DemoFile(path) as f:
            ids = f.demo_ids
            for rep in range(REPEATS + 1):
                which = rng.integers(0, DEMOS, READS)
                frames = rng.integers(0, FRAMES, READS)
                start = time.perf_counter()
                for k, j in zip(which, frames):
                    f.depth_frames(ids[k], np.array([j]))
                if rep:
                    reads.append(READS / (time.perf_counter() - start))
    return {
        "data.write_frames_per_s": statistics.median(writes),
        "data.read_frames_per_s": statistics.median(reads),
        "data.file_kib_per_frame": size / (DEMOS * FRAMES) / 1024.0,
    }


if __name__ == "__main__":
    print(run())
