"""End to end: a privileged pilot (replanning + PD tracking) succeeds in NavEnv, so the scenes are fair."""

import numpy as np
import pytest

from viden.camera import Intrinsics
from viden.geometry import to_body
from viden.sim.env import NavEnv
from viden.sim.planning import plan_path, resample_path, smooth_path
from viden.sim.robots import get_robot
from viden.sim.suites import make_suite


def _pilot_episode(scene, robot) -> dict:
    """Replans every 0.5 s to the human's current position and sends the next 32 path points at 0.8 m/s."""
    env = NavEnv(scene, robot, intrinsics=Intrinsics.zed_mini(16, 16))
    _, info = env.reset(seed=0)
    margin, path = robot.radius + 0.05, None
    for k in range(int(scene.time_limit / 0.1) + 1):
        if k % 5 == 0 or path is None:
            p = plan_path(env.world, info["pose"][:2], env.world.target_xy, margin, 0.1, 0.8)
            path = path if p is None else resample_path(smooth_path(env.world, p, margin), 0.08)
        i = int(np.argmin(np.hypot(*(path - info["pose"][:2]).T)))
        seg = path[i + 1 : i + 33] if i + 1 < len(path) else path[-1:]
        seg = np.vstack([seg, np.repeat(seg[-1:], 32 - len(seg), axis=0)])
        _, _, terminated, truncated, info = env.step(to_body(info["pose"], seg))
        if terminated or truncated:
            break
    return info


def test_pilot_solves_a_hard_scene_with_a_walking_human():
    info = _pilot_episode(make_suite("hard", seed=0)[0], get_robot("go2"))
    assert info["success"] and not info["collision"]
    assert info["min_clearance"] > 0.35


@pytest.mark.slow
@pytest.mark.parametrize("suite", ["easy", "moderate", "hard", "robustness", "indoor"])
def test_pilot_solves_every_suite_scene(suite):
    robot = get_robot("go2")
    results = [_pilot_episode(s, robot) for s in make_suite(suite, seed=0)]
    assert all(r["success"] for r in results), [(r["collision"], r["time"]) for r in results]
