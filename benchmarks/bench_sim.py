"""Simulator speed on one core: noiseless depth frames per second and the closed-loop environment step.

Figures: ``sim.depth_fps_64x64``, ``sim.depth_fps_96x96``, ``sim.depth_fps_160x120`` (noiseless ZED Mini
frames of a 10-obstacle park scene from a level Go2 camera, the robot walking a circle so the view
changes), ``sim.depth_fps_96x96_noisy`` (with stereo noise) and ``sim.env_step_ms`` (one ``NavEnv.step``
of a trajectory action: 3 control steps, world update, noisy render, detection; no policy).
Medians of several runs after a warm-up. numpy renders on one thread here (no BLAS calls).
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from viden.camera import Intrinsics
from viden.sim.camera import DepthCamera, DepthNoise
from viden.sim.env import NavEnv
from viden.sim.robots import get_robot
from viden.sim.scene import Box, Cylinder, Scene, Target
from viden.sim.world import World

FRAMES, REPEATS = 300, 5


def _scene() -> Scene:
    rng = np.random.default_rng(0)
    obstacles = [Cylinder(*np.round(rng.uniform(-5, 5, 2), 2), 0.3, 3.0) for _ in range(6)]
    obstacles += [Box(*np.round(rng.uniform(-5, 5, 2), 2), 1.5, 0.5, float(rng.uniform(-3, 3)), 0.6) for _ in range(4)]
    return Scene("bench", (-5.5, 0.0, 0.0), Target((5.0, 0.0)), tuple(obstacles))


def _poses(n: int) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.stack([5.5 * np.cos(a), 5.5 * np.sin(a), a + math.pi / 2], axis=1)


def _median_rate(fn, n: int) -> float:
    fn(min(n, 20))  # warm-up
    rates = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        fn(n)
        rates.append(n / (time.perf_counter() - t))
    return statistics.median(rates)


def run() -> dict[str, float]:
    world = World(_scene())
    poses = _poses(FRAMES)
    out: dict[str, float] = {}
    for w, h in ((64, 64), (96, 96), (160, 120)):
        cam = DepthCamera(Intrinsics.zed_mini(w, h), 0.28)
        out[f"sim.depth_fps_{w}x{h}"] = _median_rate(
            lambda n, cam=cam: [cam.render(world, p) for p in poses[:n]], FRAMES
        )
    noisy = DepthCamera(Intrinsics.zed_mini(96, 96), 0.28, noise=DepthNoise())
    rng = np.random.default_rng(0)
    out["sim.depth_fps_96x96_noisy"] = _median_rate(lambda n: [noisy.render(world, p, rng) for p in poses[:n]], FRAMES)
    env = NavEnv(_scene(), get_robot("go2"))
    env.reset(seed=0)
    turn = np.stack(
        [np.sin(0.3 * np.arange(1, 33) * 0.1) / 0.3, (1 - np.cos(0.3 * np.arange(1, 33) * 0.1)) / 0.3], axis=1
    )

    def steps(n: int) -> None:
        for _ in range(n):
            *_, terminated, truncated, _ = env.step(turn)
            if terminated or truncated:
                env.reset()

    out["sim.env_step_ms"] = 1000.0 / _median_rate(steps, 100)
    return out


if __name__ == "__main__":
    for k, v in run().items():
        print(f"{k:32s} {v:10.2f}")
