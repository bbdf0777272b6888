"""PD tracker: stays within every limit, and follows feasible trajectories."""

import math

import numpy as np
import pytest

from viden.sim.controller import PDTracker
from viden.sim.robots import get_robot, integrate


def _run(robot, trajectories, steps_per_traj=3):
    tracker = PDTracker(robot)
    pose, cmds = np.zeros(3), []
    for traj in trajectories:
        tracker.set_trajectory(traj, pose)
        for _ in range(steps_per_traj):
            cmd = tracker.command(pose)
            cmds.append(cmd)
            pose = integrate(pose, cmd, tracker.control_dt)
    return pose, np.array(cmds)


@pytest.mark.parametrize("name", ["go2", "turtlebot3", "handheld"])
def test_never_exceeds_limits(name):
    robot = get_robot(name)
    rng = np.random.default_rng(0)
    wild = [np.cumsum(rng.normal(0, 1.0, (32, 3)), axis=0) for _ in range(60)]  # far beyond any robot's speed
    wild += [np.cumsum(rng.normal(0, 1.0, (8, 2)), axis=0) for _ in range(60)]
    _, cmds = _run(robot, wild)
    dt = 1.0 / 30.0
    assert np.hypot(cmds[:, 0], cmds[:, 1]).max() <= robot.max_lin + 1e-9
    assert np.abs(cmds[:, 2]).max() <= robot.max_ang + 1e-9
    steps = np.diff(np.vstack([np.zeros(3), cmds]), axis=0)
    assert np.hypot(steps[:, 0], steps[:, 1]).max() <= robot.max_lin_acc * dt + 1e-9
    assert np.abs(steps[:, 2]).max() <= robot.max_ang_acc * dt + 1e-9
    if not robot.holonomic:
        assert np.all(cmds[:, 1] == 0.0)
    fast = np.column_stack([np.arange(1, 33) * 0.3, np.zeros(32), np.zeros(32)])  # 3 m/s straight ahead
    _, cmds = _run(robot, [fast], steps_per_traj=90)
    assert np.hypot(cmds[:, 0], cmds[:, 1]).max() == pytest.approx(robot.max_lin)  # saturates at the limit


@pytest.mark.parametrize("name", ["go2", "turtlebot3"])
def test_tracks_a_feasible_arc(name):
    robot = get_robot(name)
    v = 0.8 * robot.max_lin
    t = np.arange(1, 33) * 0.1
    k = 0.3  # curvature (1/m)
    traj = np.stack([np.sin(k * v * t) / k, (1 - np.cos(k * v * t)) / k, k * v * t], axis=1)
    pose, _ = _run(robot, [traj], steps_per_traj=96 + 30)  # 3.2 s, plus 1 s to settle
    assert np.hypot(*(pose[:2] - traj[-1, :2])) < 0.1 * max(1.0, v * 3.2)
    assert abs(math.remainder(pose[2] - traj[-1, 2], 2 * math.pi)) < 0.2


def test_holonomic_moves_sideways_without_turning():
    robot = get_robot("go2")
    traj = np.column_stack([np.zeros(20), np.linspace(0.05, 1.0, 20), np.zeros(20)])
    pose, cmds = _run(robot, [traj], steps_per_traj=90)
    assert np.hypot(*(pose[:2] - [0.0, 1.0])) < 0.05 and abs(pose[2]) < 1e-6
    assert np.abs(cmds[:, 1]).max() > 0.3


def test_rejects_bad_shape():
    with pytest.raises(ValueError, match="shape"):
        PDTracker(get_robot("go2")).set_trajectory(np.zeros((4, 5)), np.zeros(3))
