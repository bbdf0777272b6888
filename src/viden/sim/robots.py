"""Robot embodiments: their specification (``conf/robot/<name>.yaml``), kinematics and drifting odometry.

A robot's camera is at its body origin (the footprint centre), so the body frame of the policy's
trajectories and the camera frame coincide (paper section II-B); its height and pitch come from the spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from viden.geometry import se2_compose, se2_relative, wrap_angle


@dataclass(frozen=True)
class RobotSpec:
    """What the simulator, the tracker and the deploy runner need to know about a robot.

    Attributes:
        name: robot name, e.g. "go2".
        radius: footprint circle radius (m).
        max_lin: maximum linear speed (m/s), the norm of (vx, vy); the deploy scale beta = max_lin * frame period.
        max_ang: maximum yaw rate (rad/s).
        holonomic: True = can move sideways (quadruped, hand-held camera); False = unicycle (differential drive).
        camera_height: camera optical centre above the floor (m).
        camera_pitch: camera downward tilt (rad).
        max_lin_acc: linear acceleration limit (m/s^2).
        max_ang_acc: yaw acceleration limit (rad/s^2).
    """

    name: str
    radius: float
    max_lin: float
    max_ang: float
    holonomic: bool
    camera_height: float
    camera_pitch: float = 0.0
    max_lin_acc: float = 2.0
    max_ang_acc: float = 6.0

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("name", "holonomic"):
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"RobotSpec {self.name}: {f.name} must be a finite number, got {v!r}")
            if f.name != "camera_pitch" and not v > 0:
                raise ValueError(f"RobotSpec {self.name}: {f.name} must be > 0, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        if not isinstance(self.holonomic, bool):
            raise ValueError(f"RobotSpec {self.name}: holonomic must be true or false, got {self.holonomic!r}")

    def beta(self, frame_dt: float = 0.1) -> float:
        """The robot's action scale: the largest displacement per waypoint step (m)."""
        return self.max_lin * frame_dt


def robot_conf_dir() -> Path:
    """The repository's ``conf/robot`` folder, found from the package location (editable install)."""
    return Path(__file__).resolve().parents[3] / "conf" / "robot"


def get_robot(name: str) -> RobotSpec:
    """Builds the robot of ``conf/robot/<name>.yaml`` through its Hydra ``_target_``."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    path = robot_conf_dir() / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in robot_conf_dir().glob("*.yaml"))
        raise FileNotFoundError(f"no robot config {path.name} in {robot_conf_dir()}; known robots: {known}")
    spec = instantiate(OmegaConf.load(path))
    if not isinstance(spec, RobotSpec):
        raise TypeError(f"{path.name}: _target_ must build a viden.sim.robots.RobotSpec, got {type(spec).__name__}")
    return spec


def integrate(pose: np.ndarray, cmd: np.ndarray, dt: float) -> np.ndarray:
    """Moves a pose by a body-frame twist held for ``dt`` seconds (exact SE(2) exponential).

    Args:
        pose: (3,) x, y, yaw in the world.
        cmd: (3,) vx, vy (body frame, m/s), wz (rad/s).
        dt: duration (s).

    Returns:
        (3,) the new pose.
    """
    vx, vy, wz = (float(c) * dt for c in cmd)
    if abs(wz) < 1e-9:
        delta = np.array([vx, vy, wz])
    else:
        s, c = math.sin(wz), math.cos(wz)
        delta = np.array([(s * vx - (1 - c) * vy) / wz, ((1 - c) * vx + s * vy) / wz, wz])
    return se2_compose(np.asarray(pose, dtype=np.float64), delta)


@dataclass(frozen=True)
class OdometryNoise:
    """Odometry drift: a per-episode scale error on distance, a yaw bias, and per-step random walk.

    Attributes:
        scale_std: std of the (fixed per episode) relative error on travelled distance.
        yaw_bias_std: std of the (fixed per episode) yaw drift rate (rad per metre travelled).
        xy_walk: random walk std per sqrt(metre travelled) on position (m).
        yaw_walk: random walk std per sqrt(metre travelled) on yaw (rad).
    """

    scale_std: float = 0.02
    yaw_bias_std: float = 0.003
    xy_walk: float = 0.01
    yaw_walk: float = 0.005


class Odometry:
    """The robot's own pose estimate, relative to its start: ground-truth motion corrupted by seeded drift."""

    def __init__(self, start: np.ndarray, noise: OdometryNoise | None, rng: np.random.Generator) -> None:
        self.noise, self.rng = noise, rng
        self._scale = 1.0 + (rng.normal(0.0, noise.scale_std) if noise else 0.0)
        self._yaw_bias = rng.normal(0.0, noise.yaw_bias_std) if noise else 0.0
        self._last = np.asarray(start, dtype=np.float64).copy()
        self.pose = np.zeros(3)

    def update(self, true_pose: np.ndarray) -> np.ndarray:
        """Integrates the motion since the last update; returns the (3,) odometry pose (start = origin)."""
        delta = se2_relative(self._last, np.asarray(true_pose, dtype=np.float64))
        self._last = np.asarray(true_pose, dtype=np.float64).copy()
        if self.noise is not None:
            dist = float(np.hypot(delta[0], delta[1]))
            n = self.noise
            delta = delta * np.array([self._scale, self._scale, 1.0])
            delta[:2] += self.rng.normal(0.0, n.xy_walk * math.sqrt(dist), 2)
            delta[2] = wrap_angle(delta[2] + self._yaw_bias * dist + self.rng.normal(0.0, n.yaw_walk * math.sqrt(dist)))
        self.pose = se2_compose(self.pose, delta)
        return self.pose.copy()
