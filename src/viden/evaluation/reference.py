"""The reference policy ``straight``: always drives straight ahead at the robot's maximum speed.

It has the deploy runner's interface (``reset()``, ``step(...) -> RunnerOutput``, ``settings``), so the
closed loop drives it exactly as it drives a trained policy. It sanity-checks the scorer: it must reach a
human standing straight ahead and must collide with an obstacle in the way.
"""

from __future__ import annotations

import numpy as np

from viden.camera import Intrinsics
from viden.deploy.runner import RunnerOutput
from viden.deploy.settings import RunnerSettings

STRAIGHT = "straight"


class StraightPolicy:
    """Plans ``execute`` waypoints straight ahead, ``beta`` metres apart (max speed x frame period).

    Args:
        settings: deployment settings; only ``horizon``, ``execute``, ``beta`` and ``camera`` are used.
    """

    name = STRAIGHT

    def __init__(self, settings: RunnerSettings):
        self.settings = settings

    @classmethod
    def for_robot(cls, robot, rate_hz: float = 10.0, image_size: tuple[int, int] = (96, 96)) -> StraightPolicy:
        """The straight policy of ``robot`` (a ``RobotSpec``) at the given camera rate and resolution."""
        h, w = image_size
        settings = RunnerSettings(
            rate_hz=rate_hz,
            image_size=(h, w),
            camera=Intrinsics.zed_mini(w, h),
            beta=float(robot.max_lin) / rate_hz,
            robot=str(robot.name),
            max_lin=float(robot.max_lin),
            max_ang=float(robot.max_ang),
            holonomic=bool(robot.holonomic),
        )
        return cls(settings)

    def reset(self) -> None:
        """Nothing to forget."""

    def step(self, depth: np.ndarray, stamp: float, **_: object) -> RunnerOutput:
        """Ignores every input and returns the straight trajectory.

        Args:
            depth: (H, W) metres (unused).
            stamp: frame time in seconds (unused).

        Returns:
            ``RunnerOutput`` with ``waypoints`` (execute, 3) = ((k + 1) beta, 0, 0) and ``full`` (horizon, 3).
        """
        s = self.settings
        full = np.zeros((s.horizon, 3), np.float32)
        full[:, 0] = s.beta * np.arange(1, s.horizon + 1)
        return RunnerOutput(waypoints=full[: s.execute], full=full, stop=False, reason="ok", latency_ms=0.0)
