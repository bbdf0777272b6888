"""NavEnv: spaces, closed-loop success, collision, time limit, pushes, detection visibility, seeding."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from viden.camera import Intrinsics
from viden.geometry import to_body
from viden.sim.detector import DetectorParams
from viden.sim.env import NavEnv
from viden.sim.robots import get_robot
from viden.sim.scene import Box, Push, Scene, Target

SMALL = Intrinsics.zed_mini(32, 24)


def _env(scene: Scene, **kw) -> NavEnv:
    return NavEnv(scene, get_robot("go2"), intrinsics=SMALL, **kw)


def _go_to_human(obs_info_pose, human, speed=0.8):
    """A privileged trajectory: straight at the human, 32 steps at ``speed``."""
    rel = to_body(obs_info_pose, human)
    d = max(np.hypot(*rel), 1e-9)
    steps = np.minimum(np.arange(1, 33) * speed * 0.1, d)
    return np.column_stack([rel[0] / d * steps, rel[1] / d * steps])


def test_spaces_and_checker():
    env = _env(Scene("e", (0.0, 0.0, 0.0), Target((4.0, 0.0))))
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert obs["depth"].shape == (24, 32) and obs["depth"].dtype == np.float32
    assert obs["detected"] == 1 and obs["box"][0] < 16 < obs["box"][2]  # a box around the image centre
    check_env(env, skip_render_check=True)


def test_reaches_a_static_human():
    env = _env(Scene("e", (0.0, 0.0, 0.3), Target((4.0, 1.0)), time_limit=20.0))
    _, info = env.reset(seed=0)
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(_go_to_human(info["pose"], info["target_xy"]))
        if terminated or truncated:
            break
    assert info["success"] and not info["collision"] and reward == 1.0
    assert info["distance_to_target"] <= 1.0
    assert info["path_length"] == pytest.approx(np.hypot(4.0, 1.0) - 1.0, abs=0.15)
    assert info["time"] < 8.0


def test_collision_with_a_wall_terminates():
    wall = Box(2.0, 0.0, 0.2, 4.0, 0.0, 1.0)
    env = _env(Scene("c", (0.0, 0.0, 0.0), Target((5.0, 0.0)), (wall,)))
    env.reset(seed=0)
    straight = np.column_stack([np.arange(1, 33) * 0.1, np.zeros(32)])
    for _ in range(100):
        _, reward, terminated, _, info = env.step(straight)
        if terminated:
            break
    assert info["collision"] and not info["success"] and reward == -1.0
    assert info["pose"][0] == pytest.approx(2.0 - 0.1 - 0.35, abs=0.05)  # stopped where the footprint touched
    assert info["min_clearance"] <= 0.35


def test_time_limit_truncates_at_the_known_step():
    env = _env(Scene("t", (0.0, 0.0, 0.0), Target((5.0, 0.0)), time_limit=2.0), action="velocity")
    env.reset(seed=0)
    n = 0
    while True:
        n += 1
        _, _, terminated, truncated, info = env.step(np.zeros(3))
        if terminated or truncated:
            break
    assert truncated and not terminated and n == 20 and info["time"] == pytest.approx(2.0)


def test_push_displaces_a_standing_robot():
    scene = Scene("p", (0.0, 0.0, 0.0), Target((5.0, 0.0)), pushes=(Push(0.5, 0.3, -0.2, 0.2),))
    env = _env(scene, action="velocity", odometry_noise=None)
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, info = env.step(np.zeros(3))
    np.testing.assert_allclose(info["pose"], [0.3, -0.2, 0.0], atol=1e-9)
    np.testing.assert_allclose(env.odom_pose, [0.3, -0.2, 0.0], atol=1e-9)  # odometry sees it (visual odometry)


def test_detection_visibility():
    no_miss = DetectorParams(miss_prob=0.0)
    env = _env(Scene("v", (0.0, 0.0, 0.0), Target((4.0, 0.0)), (Box(2.0, 0.0, 0.2, 2.0, 0.0, 2.0),)), detector=no_miss)
    obs, _ = env.reset(seed=0)
    assert obs["detected"] == 0 and np.all(obs["box"] == 0)  # hidden behind a tall box
    env = _env(Scene("v", (0.0, 0.0, 0.0), Target((4.0, 0.0)), (Box(2.0, 0.0, 0.2, 2.0, 0.0, 0.3),)), detector=no_miss)
    assert env.reset(seed=0)[0]["detected"] == 1  # a low box does not hide a standing person
    env = _env(Scene("v", (0.0, 0.0, 0.0), Target((-4.0, 0.0))), detector=no_miss)
    assert env.reset(seed=0)[0]["detected"] == 0  # behind the robot
    env = _env(Scene("v", (0.0, 0.0, 0.0), Target((9.0, 0.0)), bounds=(-12, -12, 12, 12)), detector=no_miss)
    assert env.reset(seed=0)[0]["detected"] == 0  # beyond the detector's 8 m range


def test_seeded_runs_repeat():
    scene = Scene("s", (0.0, 0.0, 0.0), Target((4.0, 1.0)), (Box(2.0, -1.0, 0.5, 0.5),), lighting="low")
    runs = []
    for _ in range(2):
        env = _env(scene)
        obs, info = env.reset(seed=42)
        for _ in range(5):
            obs, *_, info = env.step(_go_to_human(obs["odometry"], info["target_xy"]))
        runs.append((obs["depth"], obs["box"], obs["odometry"]))
    for a, b in zip(*runs):
        np.testing.assert_array_equal(a, b)


def test_the_fence_stops_a_robot_leaving_the_arena():
    """Driving straight at the arena's edge (2 m away) ends in a collision with the fence, recorded as such."""
    scene = Scene("f", (4.0, 0.0, 0.0), Target((-4.0, 0.0)), bounds=(-6.0, -6.0, 6.0, 6.0), time_limit=10.0)
    env = _env(scene, odometry_noise=None)
    env.reset(seed=0)
    straight = np.column_stack([np.arange(1, 33) * 0.1, np.zeros(32)])
    for _ in range(100):
        _, reward, terminated, _, info = env.step(straight)
        if terminated:
            break
    assert info["collision"] and info["collided_with"] == "fence" and reward == -1.0
    assert info["pose"][0] == pytest.approx(6.0 - 0.35, abs=0.05)  # the footprint touched the fence's inner face
    # the fence is seen: straight ahead at the edge, the depth is the distance to its face
    depth = NavEnv(scene, get_robot("go2"), intrinsics=SMALL, depth_noise=None).reset(seed=0)[0]["depth"]
    assert depth[12, 16] == pytest.approx(2.0, abs=0.01)
    # an open scene (fence: false) lets it leave
    env = _env(Scene("o", (4.0, 0.0, 0.0), Target((-4.0, 0.0)), fence=False, time_limit=3.0), odometry_noise=None)
    env.reset(seed=0)
    for _ in range(30):
        *_, terminated, truncated, info = env.step(straight)
        if terminated or truncated:
            break
    assert not info["collision"] and info["pose"][0] > 6.0
