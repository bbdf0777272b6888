"""Demo synthesis speed at 96x96: whole demos (scene, walk, render, detect, extract s_t, odometry) on one core.

Figures: ``demos.synth_demos_per_s`` and ``demos.synth_frames_per_s`` (``viden.demos.synth.synthesize`` of a
small batch into a temporary demo file, writing and compression included, one worker), plus
``demos.walk_per_s`` (the demonstrator's walk alone: planning and walking, no rendering) as a breakdown.
Medians of a few runs after a warm-up run; the batch mixes task-centric and task-agnostic demos (kappa 0.25).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from viden.demofile.file import DemoFile
from viden.demos.demonstrator import Demonstrator
from viden.demos.synth import demo_scene
from viden.sim.world import World

DEMOS, REPEATS = 4, 3


def run() -> dict[str, float]:
    from viden.demos.synth import synthesize

    demos_per_s, frames_per_s, walks_per_s = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(REPEATS + 1):  # the first round is the warm-up
            path = Path(tmp) / f"bench_{rep}.h5"
            start = time.perf_counter()
            synthesize(path, DEMOS, seed=rep, explore_fraction=0.25, image_size=(96, 96), progress=False)
            elapsed = time.perf_counter() - start
            with DemoFile(path) as f:
                frames = sum(f.meta(d)["length"] for d in f.demo_ids)
            if rep:
                demos_per_s.append(DEMOS / elapsed)
                frames_per_s.append(frames / elapsed)
    demonstrator = Demonstrator()
    for rep in range(REPEATS + 1):
        start = time.perf_counter()
        for i in range(DEMOS):
            scene, _ = demo_scene("outdoor", 100 + rep, i, 0, explore=False)
            demonstrator.walk_to_target(World(scene), np.random.default_rng(i))
        if rep:
            walks_per_s.append(DEMOS / (time.perf_counter() - start))
    return {
        "demos.synth_demos_per_s": statistics.median(demos_per_s),
        "demos.synth_frames_per_s": statistics.median(frames_per_s),
        "demos.walk_per_s": statistics.median(walks_per_s),
    }


if __name__ == "__main__":
    for name, value in run().items():
        print(f"{name}: {value:.2f}")
