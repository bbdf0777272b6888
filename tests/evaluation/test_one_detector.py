"""One detector: the same scene, pose and seeds give the same box and target in synthesis and in the closed loop."""

from __future__ import annotations

import numpy as np

from viden.demos.demonstrator import Walk
from viden.demos.synth import SynthSettings, record
from viden.deploy.runner import PolicyRunner
from viden.evaluation.reference import StraightPolicy
from viden.sim.detector import DetectorParams
from viden.sim.env import NavEnv
from viden.sim.scene import Box, Scene, Target
from viden.sim.world import World


class _Locator(PolicyRunner):
    """Only the runner's box -> target step (no network)."""

    def __init__(self, settings):
        self.settings = settings


def test_synthesis_and_closed_loop_see_the_same_detection(go2):
    # a person behind a bench: the detector fires on head and shoulders and boxes down to the bench
    scene = Scene("det", (0.0, 0.3, 0.05), Target((4.5, 0.0)), (Box(2.2, 0.0, 0.5, 1.6, 0.0, 0.6),))
    params = DetectorParams(miss_prob=0.0)
    pose = np.array(scene.robot_start)
    walk = Walk(np.zeros(1), pose[None], np.array([go2.camera_height]), np.array([scene.target.start]), "target")
    rngs = [np.random.default_rng(s) for s in (11, 12, 13)]  # depth noise, detector, odometry
    settings = SynthSettings(detector=params)
    rec = record(walk, World(scene), settings, rngs)

    env = NavEnv(scene, go2, intrinsics=settings.camera, detector=params)
    env.reset(seed=0)
    env._cam_rng, env._det_rng = np.random.default_rng(11), np.random.default_rng(12)  # the synthesis' seeds
    obs = env._observe()
    assert obs["detected"] == 1 and rec["target_visible"][0]
    np.testing.assert_array_equal(obs["depth"], rec["depth"][0])
    np.testing.assert_array_equal(obs["box"], rec["bbox"][0])
    runner = _Locator(StraightPolicy.for_robot(go2).settings)
    target = runner.locate(obs["box"], obs["depth"])
    np.testing.assert_allclose(target, rec["target"][0], rtol=1e-6)
    # and the target is the person (its front surface 4.25 m ahead, slightly right), not the nearer bench
    assert 4.0 < target[0] < 4.5
