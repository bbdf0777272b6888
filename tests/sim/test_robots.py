"""Robot specs: YAML configs build through Hydra, kinematics integrate exactly, odometry drifts seededly."""

import math

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from viden.sim.robots import Odometry, OdometryNoise, RobotSpec, get_robot, integrate, robot_conf_dir


def test_robot_yamls_build_through_hydra():
    names = sorted(p.stem for p in robot_conf_dir().glob("*.yaml"))
    assert {"go2", "turtlebot3", "handheld"} <= set(names)
    for name in names:
        spec = instantiate(OmegaConf.load(robot_conf_dir() / f"{name}.yaml"))
        assert isinstance(spec, RobotSpec) and spec == get_robot(name) and spec.name == name
    go2, tb3 = get_robot("go2"), get_robot("turtlebot3")
    assert go2.holonomic and not tb3.holonomic
    assert (tb3.radius, tb3.max_lin, tb3.max_ang) == (0.105, 0.22, 2.84)
    assert go2.camera_height == 0.28 and go2.beta() == pytest.approx(0.1)


def test_unknown_robot_and_bad_field():
    with pytest.raises(FileNotFoundError, match="known robots"):
        get_robot("r2d2")
    with pytest.raises(ValueError, match="radius must be > 0, got -1"):
        RobotSpec("x", -1, 1.0, 1.0, True, 0.3)


def test_integrate_arc_exactly():
    pose = np.zeros(3)
    for _ in range(30):  # a quarter circle of radius 1 at 1 m/s, in 30 steps
        pose = integrate(pose, np.array([1.0, 0.0, 1.0]), math.pi / 2 / 30)
    np.testing.assert_allclose(pose, [1.0, 1.0, math.pi / 2], atol=1e-12)
    side = integrate(np.array([0.0, 0.0, math.pi / 2]), np.array([0.0, 1.0, 0.0]), 2.0)
    np.testing.assert_allclose(side, [-2.0, 0.0, math.pi / 2], atol=1e-12)  # sideways = to the robot's left


def test_odometry_drift_is_seeded_and_exact_without_noise():
    truth = [np.array([0.2 * i, 0.002 * i * i, 0.004 * i]) for i in range(50)]  # about 10 m
    clean = Odometry(truth[0], None, np.random.default_rng(0))
    for p in truth:
        out = clean.update(p)
    np.testing.assert_allclose(out, truth[-1], atol=1e-9)
    runs = []
    for _ in range(2):
        odo = Odometry(truth[0], OdometryNoise(), np.random.default_rng(5))
        runs.append([odo.update(p) for p in truth][-1])
    np.testing.assert_array_equal(runs[0], runs[1])
    assert 1e-4 < np.hypot(*(runs[0][:2] - truth[-1][:2])) < 1.0
