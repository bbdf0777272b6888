"""A PD waypoint tracker: a body-frame trajectory (one waypoint per camera frame) -> 30 Hz velocity commands.

The trajectory is given in the body frame at the time it is issued (the policy's output); waypoint ``i``
is due ``(i + 1) * frame_dt`` seconds later. At each control step the tracker follows a point
``lookahead`` seconds ahead on the reference: a proportional term on that point's offset (which equals the
reference velocity in steady state when ``kp = 1 / lookahead``) plus a derivative term on the offset's
change, then enforces the robot's speed and acceleration limits. Unicycles turn towards the point and
slow down while facing away; holonomic robots translate directly and turn towards the trajectory's heading
(its yaw column when given, else the direction of travel).
"""

from __future__ import annotations

import math

import numpy as np

from viden.geometry import se2_relative, to_body, wrap_angle
from viden.sim.robots import RobotSpec


class PDTracker:
    """Tracks body-frame trajectories within a robot's limits.

    Args:
        robot: limits and kinematics.
        control_dt: control period (s); 1/30 by default.
        frame_dt: spacing of the trajectory's waypoints (s); one camera frame, 0.1 by default.
        lookahead: how far ahead on the reference to aim (s).
        kd: derivative gain on the aim point's offset (s).
        kp_yaw: heading gain (1/s).
    """

    def __init__(
        self,
        robot: RobotSpec,
        control_dt: float = 1.0 / 30.0,
        frame_dt: float = 0.1,
        lookahead: float = 0.3,
        kd: float = 0.05,
        kp_yaw: float = 3.0,
    ) -> None:
        self.robot, self.control_dt, self.frame_dt = robot, control_dt, frame_dt
        self.lookahead, self.kd, self.kp_yaw = lookahead, kd, kp_yaw
        self.reset()

    def reset(self) -> None:
        """Forgets the trajectory and the last command (the robot stands still)."""
        self._ref: np.ndarray | None = None
        self._issued = np.zeros(3)
        self._tau = 0.0
        self._cmd = np.zeros(3)
        self._prev_err: np.ndarray | None = None

    @property
    def last_command(self) -> np.ndarray:
        """(3,) the last command sent (vx, vy, wz)."""
        return self._cmd.copy()

    def set_trajectory(self, trajectory: np.ndarray, odom_pose: np.ndarray) -> None:
        """Starts tracking a new trajectory.

        Args:
            trajectory: (k, 2) positions or (k, 3) poses (x, y, yaw) in the body frame at ``odom_pose``,
                waypoint i due (i + 1) * frame_dt from now.
            odom_pose: (3,) the robot's odometry pose now.
        """
        traj = np.asarray(trajectory, dtype=np.float64)
        if traj.ndim != 2 or traj.shape[1] not in (2, 3) or len(traj) == 0:
            raise ValueError(f"trajectory must have shape (k, 2) or (k, 3) with k >= 1, got {traj.shape}")
        if traj.shape[1] == 2:
            steps = np.diff(np.vstack([np.zeros(2), traj]), axis=0)
            moving = np.hypot(steps[:, 0], steps[:, 1]) > 1e-3
            heading = np.arctan2(steps[:, 1], steps[:, 0])
            for i in range(len(heading)):  # hold the last heading while (nearly) standing
                if not moving[i]:
                    heading[i] = heading[i - 1] if i else 0.0
            traj = np.column_stack([traj, heading])
        self._ref = np.vstack([np.zeros(3), traj])  # (k+1, 3), times 0, dt, ..., k dt
        self._ref[:, 2] = np.unwrap(self._ref[:, 2])
        self._issued = np.asarray(odom_pose, dtype=np.float64).copy()
        self._tau = 0.0
        self._prev_err = None

    def _reference(self, tau: float) -> np.ndarray:
        times = np.arange(len(self._ref)) * self.frame_dt
        return np.array([np.interp(tau, times, self._ref[:, k]) for k in range(3)])

    def command(self, odom_pose: np.ndarray) -> np.ndarray:
        """The next velocity command; advances the tracker's clock by one control period.

        Args:
            odom_pose: (3,) the robot's odometry pose now (same frame as given to ``set_trajectory``).

        Returns:
            (3,) vx, vy (body frame, m/s; vy = 0 for a unicycle) and wz (rad/s), within the robot's limits.
        """
        if self._ref is None:
            return self.limit(np.zeros(3))
        here = se2_relative(self._issued, np.asarray(odom_pose, dtype=np.float64))  # pose in the issue frame
        aim = self._reference(self._tau + self.lookahead)
        err = to_body(here, aim[:2])  # (2,) aim point in the current body frame
        derr = np.zeros(2) if self._prev_err is None else (err - self._prev_err) / self.control_dt
        self._prev_err = err
        self._tau += self.control_dt
        v = err / self.lookahead + self.kd * derr
        if self.robot.holonomic:
            yaw_err = float(wrap_angle(aim[2] - here[2]))
            cmd = np.array([v[0], v[1], self.kp_yaw * yaw_err])
        else:
            dist = float(np.hypot(*err))
            heading = math.atan2(err[1], err[0]) if dist > 0.02 else float(wrap_angle(aim[2] - here[2]))
            speed = float(v[0]) * max(0.0, math.cos(heading)) if dist > 0.02 else 0.0
            cmd = np.array([speed, 0.0, self.kp_yaw * heading])
        return self.limit(cmd)

    def limit(self, cmd: np.ndarray) -> np.ndarray:
        """Clips a (3,) command to the speed limits, then to the acceleration limits from the last command sent;
        it becomes the last command."""
        cmd = np.array(cmd, dtype=np.float64)
        r = self.robot
        if not r.holonomic:
            cmd[1] = 0.0
        lin = float(np.hypot(cmd[0], cmd[1]))
        if lin > r.max_lin:
            cmd[:2] *= r.max_lin / lin
        cmd[2] = float(np.clip(cmd[2], -r.max_ang, r.max_ang))
        dv = cmd[:2] - self._cmd[:2]
        step = float(np.hypot(*dv))
        if step > r.max_lin_acc * self.control_dt:
            cmd[:2] = self._cmd[:2] + dv * (r.max_lin_acc * self.control_dt / step)
        dw = r.max_ang_acc * self.control_dt
        cmd[2] = float(np.clip(cmd[2], self._cmd[2] - dw, self._cmd[2] + dw))
        self._cmd = cmd.copy()
        return cmd
