"""A gymnasium environment: a robot with a depth camera and a human detector in a scene, driven closed loop.

One ``step`` is one camera period (0.1 s): the action, a body-frame trajectory (k, 2|3) tracked by the PD
controller (or a constant velocity command), runs for three 30 Hz control steps while the world moves,
pushes displace the robot and collisions and success are checked at every control step. A collision records
what was hit (``info["collided_with"]``: "obstacle", "fence" (the arena's edge) or "human").

Observation (``Dict``): ``depth`` (H, W) float32 metres (0 = invalid), ``box`` (4,) float32 the person
detector's box (u_min, v_min, u_max, v_max) in the depth image (zeros when nothing is detected),
``detected`` 0/1, and ``odometry`` (3,) the robot's drifting pose estimate relative to its start. The
detector is the one that labelled the demonstrations (``viden.sim.detector.SimDetector``); a policy locates
the box in the depth itself (``viden.demos.target.target_from_box``), as on the robot. ``info`` carries
ground truth.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from viden.camera import Intrinsics
from viden.geometry import to_body
from viden.sim.camera import DepthCamera, DepthNoise
from viden.sim.controller import PDTracker
from viden.sim.detector import DetectorParams, SimDetector
from viden.sim.robots import Odometry, OdometryNoise, RobotSpec, integrate
from viden.sim.scene import Scene
from viden.sim.world import World

AUTO = "auto"


class NavEnv(gym.Env):
    """Closed-loop navigation towards the human of a scene.

    Args:
        scene: the scene.
        robot: the embodiment (footprint, limits, camera mounting).
        intrinsics: the depth camera; ``Intrinsics.zed_mini()`` (96x96) by default.
        depth_noise: "auto" = by the scene's lighting, None = clean depth, or a ``DepthNoise``.
        odometry_noise: odometry drift, or None for perfect odometry.
        detector: the person detector's parameters (``conf/detector/sim.yaml``; the demonstrations' detector).
        action: "trajectory" (body-frame (k, 2|3) waypoints, one per frame) or "velocity" (vx, vy, wz).
        horizon: k of the trajectory action space (steps beyond the first 3 frames only matter while tracked).
        frame_dt: camera period (s). control_steps: control steps per camera period (3 = 30 Hz).
        render_mode: None or "rgb_array" (a top-down picture).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scene: Scene,
        robot: RobotSpec,
        intrinsics: Intrinsics | None = None,
        depth_noise: DepthNoise | str | None = AUTO,
        odometry_noise: OdometryNoise | None = OdometryNoise(),  # noqa: B008 (frozen dataclass)
        detector: DetectorParams | None = None,
        action: str = "trajectory",
        horizon: int = 32,
        frame_dt: float = 0.1,
        control_steps: int = 3,
        render_mode: str | None = None,
    ) -> None:
        if action not in ("trajectory", "velocity"):
            raise ValueError(f"NavEnv.action must be 'trajectory' or 'velocity', got {action!r}")
        self.scene, self.robot = scene, robot
        self.intrinsics = intrinsics or Intrinsics.zed_mini()
        noise = DepthNoise.for_lighting(scene.lighting) if depth_noise == AUTO else depth_noise
        self.camera = DepthCamera(self.intrinsics, robot.camera_height, robot.camera_pitch, noise)
        self.odometry_noise = odometry_noise
        self.detector = SimDetector(self.intrinsics, detector)
        self.action_kind, self.frame_dt, self.control_steps = action, frame_dt, control_steps
        self.control_dt = frame_dt / control_steps
        self.render_mode = render_mode
        self.tracker = PDTracker(robot, self.control_dt, frame_dt)
        k = self.intrinsics
        self.observation_space = spaces.Dict(
            {
                "depth": spaces.Box(0.0, k.max_depth, (k.height, k.width), np.float32),
                "box": spaces.Box(0.0, float(max(k.width, k.height)), (4,), np.float32),
                "detected": spaces.Discrete(2),
                "odometry": spaces.Box(-1e4, 1e4, (3,), np.float64),
            }
        )
        if action == "trajectory":
            self.action_space = spaces.Box(-50.0, 50.0, (horizon, 3), np.float64)  # metres / radians
        else:
            lim = np.array([robot.max_lin, robot.max_lin if robot.holonomic else 0.0, robot.max_ang])
            self.action_space = spaces.Box(-lim, lim, (3,), np.float64)
        self.world = World(scene)
        self.trajectory: list[np.ndarray] = []

    # ---- gymnasium API ----------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        cam_seed, odo_seed, det_seed = self.np_random.integers(0, 2**63 - 1, 3)
        self._cam_rng = np.random.default_rng(int(cam_seed))
        self._det_rng = np.random.default_rng(int(det_seed))
        self.t, self.path_length, self.collided, self.succeeded = 0.0, 0.0, False, False
        self.collided_with: str | None = None
        self.world = World(self.scene)
        self.pose = np.array(self.scene.robot_start, dtype=np.float64)
        self.odometry = Odometry(self.pose, self.odometry_noise, np.random.default_rng(int(odo_seed)))
        self.odom_pose = np.zeros(3)
        self.tracker.reset()
        self.min_clearance = float(self.world.clearance(self.pose[:2], include_target=False))
        self.trajectory = [self.pose.copy()]
        self._check()
        return self._observe(), self._info()

    def step(self, action: np.ndarray) -> tuple[dict, float, bool, bool, dict]:
        action = np.asarray(action, dtype=np.float64)
        if self.action_kind == "trajectory":
            self.tracker.set_trajectory(action, self.odom_pose)
        elif action.shape != (3,):
            raise ValueError(f"velocity action must have shape (3,) = (vx, vy, wz), got {action.shape}")
        for _ in range(self.control_steps):
            if self.collided or self.succeeded:
                break
            if self.action_kind == "trajectory":
                cmd = self.tracker.command(self.odom_pose)
            else:
                cmd = self.tracker.limit(action)
            new = integrate(self.pose, cmd, self.control_dt)
            new[:2] += self._push(self.t, self.t + self.control_dt)
            self.path_length += float(np.hypot(*(new[:2] - self.pose[:2])))
            self.pose = new
            self.t += self.control_dt
            self.world.step(self.t)
            self.odom_pose = self.odometry.update(self.pose)
            self._check()
        self.trajectory.append(self.pose.copy())
        terminated = self.collided or self.succeeded
        truncated = not terminated and self.t >= self.scene.time_limit - 1e-9
        reward = 1.0 if self.succeeded else (-1.0 if self.collided else 0.0)
        return self._observe(), reward, terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from viden.sim.render import topdown_image

        return topdown_image(self.world, [np.array(self.trajectory)], robot_pose=self.pose, radius=self.robot.radius)

    # ---- internals --------------------------------------------------------------------------------------------

    def _push(self, t0: float, t1: float) -> np.ndarray:
        """World-frame displacement (2,) of the scene's pushes during [t0, t1)."""
        d = np.zeros(2)
        for p in self.scene.pushes:
            overlap = max(0.0, min(t1, p.t + p.duration) - max(t0, p.t))
            d += np.array([p.dx, p.dy]) * (overlap / p.duration)
        return d

    def _check(self) -> None:
        clear = float(self.world.clearance(self.pose[:2], include_target=False))
        self.min_clearance = min(self.min_clearance, clear)
        human = self.world.target_xy
        human_gap = float(np.hypot(*(human - self.pose[:2]))) - self.scene.target.radius
        r = self.robot.radius
        if not self.collided and (clear <= r or human_gap <= r):
            self.collided = True
            if human_gap <= r:
                self.collided_with = "human"
            elif float(self.world.fence_clearance(self.pose[:2])) <= r:
                self.collided_with = "fence"
            else:
                self.collided_with = "obstacle"
        if not self.collided and np.hypot(*(human - self.pose[:2])) <= self.scene.goal_radius:
            self.succeeded = True

    def detect(self) -> np.ndarray | None:
        """The person detector's (4,) box in this frame's depth image, or None."""
        det = self.detector.detect(self.world, self.pose, self.robot.camera_height, self._det_rng)
        return None if det is None else det.box

    def _observe(self) -> dict[str, Any]:
        box = self.detect()
        return {
            "depth": self.camera.render(self.world, self.pose, self._cam_rng),
            "box": np.zeros(4, np.float32) if box is None else box,
            "detected": int(box is not None),
            "odometry": self.odom_pose.copy(),
        }

    def _info(self) -> dict[str, Any]:
        return {
            "collision": self.collided,
            "collided_with": self.collided_with,
            "success": self.succeeded,
            "time": self.t,
            "path_length": self.path_length,
            "min_clearance": self.min_clearance,
            "pose": self.pose.copy(),
            "target_xy": self.world.target_xy,
            "target_body": to_body(self.pose, self.world.target_xy),
            "distance_to_target": float(np.hypot(*(self.world.target_xy - self.pose[:2]))),
        }
