"""Draws ``docs/img/candidates.png``: K = 8 candidate plans over a depth frame of Table I moderate, as replay does.

``python docs/img/candidates.py <checkpoint> docs/img/candidates.png``: drives each moderate scene (seed 0) with
the runner at ``candidates=8`` and keeps the frame where the most candidates were rejected while one was kept.
"""

from __future__ import annotations

import sys

import cv2
import numpy as np

from viden.deploy.draw import draw_frame
from viden.deploy.runner import PolicyRunner
from viden.evaluation.policies import SIM_SETTINGS
from viden.sim.env import NavEnv
from viden.sim.robots import get_robot
from viden.sim.suites import moderate


def main(ckpt: str, out: str, frames: int = 80) -> None:
    robot = get_robot("go2")
    runner = PolicyRunner.from_checkpoint(ckpt, robot=robot, settings={**SIM_SETTINGS, "candidates": 8}, seed=0)
    best = None  # (rejected, scene, frame, depth, output)
    for scene in moderate(0):
        env = NavEnv(scene, robot, intrinsics=runner.settings.camera, frame_dt=0.1)
        obs, info = env.reset(seed=0)
        runner.reset()
        for i in range(frames):
            box = obs["box"] if obs["detected"] else None
            o = runner.step(obs["depth"], info["time"], box=box, odom=obs["odometry"])
            if o.rejected is not None and not o.stop and (best is None or o.rejected.sum() > best[0]):
                best = (int(o.rejected.sum()), scene.name, i, obs["depth"].copy(), o)
            obs, _, terminated, truncated, info = env.step(np.zeros((16, 3)) if o.stop else o.waypoints)
            if terminated or truncated:
                break
    rejected, name, i, depth, o = best
    img = draw_frame(depth, o, runner.settings.camera, robot.camera_height, runner.settings.max_depth, scale=4)
    cv2.imwrite(out, img[..., ::-1])
    print(f"{name} frame {i}: {rejected} of 8 rejected, candidate {o.chosen} driven -> {out}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
