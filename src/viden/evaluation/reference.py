"""Reference policies that need no checkpoint, named in place of one (``eval.py checkpoint=<name>``).

- ``straight``: always drives straight ahead at the robot's maximum speed. It sanity-checks the scorer: it must
  reach a human standing straight ahead and must collide with an obstacle in the way.
- ``reactive``: the classical row, the controller a robot user would try first (``viden.demos.reactive``): depth
  projected to a scan, the free heading nearest the detected person, moving on along the freest way while no
  one is seen. It sees what a policy sees (the depth frame, the detector's box located in the depth, odometry)
  and calibrates the benchmark: what the observation alone allows.
- ``reactive_forward``: the same controller searching with no memory of its way: the search point is set ahead of
  the current heading every frame (``ReactiveParams.search`` = "ahead"). It measures what a search that a policy
  seeing only its last frames could imitate achieves.
- ``reactive_farthest``: the same, the search point set every frame along the bearing that the current depth
  frame shows free farthest (``ReactiveParams.search`` = "farthest"): another memoryless search.
- ``goal_only``: heads straight for the detected person (or where it was last seen, carried by odometry) at the
  robot's maximum speed, with no avoidance at all; straight ahead while no one has been seen. It calibrates a
  level from below: where it succeeds, the obstacles did not decide the trial.
- ``planner``: privileged: it knows the map and the human's true position and follows the simulator's
  shortest path (``viden.sim.planning``), replanned every half second. The ceiling a scene allows.

They have the deploy runner's interface (``settings``, ``reset()``, ``step(...) -> RunnerOutput``), so the
closed loop drives them exactly as it drives a trained policy; a privileged one also has ``attach(env)``,
which the closed loop calls after each reset.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import numpy as np

from viden.camera import Intrinsics
from viden.demos.reactive import ReactiveController, ReactiveParams
from viden.demos.target import target_from_box
from viden.deploy.runner import RunnerOutput
from viden.deploy.settings import RunnerSettings
from viden.geometry import to_body, to_world
from viden.sim.planning import plan_path, resample_path, smooth_path

STRAIGHT, REACTIVE, PLANNER, GOAL_ONLY = "straight", "reactive", "planner", "goal_only"
REACTIVE_FORWARD, REACTIVE_FARTHEST = "reactive_forward", "reactive_farthest"
REFERENCES = (STRAIGHT, GOAL_ONLY, REACTIVE, REACTIVE_FORWARD, REACTIVE_FARTHEST, PLANNER)


def is_reference(checkpoint: str) -> bool:
    """Whether a ``checkpoint=`` value names a reference policy rather than a file."""
    return str(checkpoint) in REFERENCES


def reference_settings(robot, rate_hz: float = 10.0, image_size: tuple[int, int] = (96, 96)) -> RunnerSettings:
    """Runner settings of a reference policy for ``robot`` (a ``RobotSpec``): the project's camera and rate."""
    h, w = image_size
    return RunnerSettings(
        rate_hz=rate_hz,
        image_size=(h, w),
        camera=Intrinsics.zed_mini(w, h),
        beta=float(robot.max_lin) / rate_hz,
        robot=str(robot.name),
        max_lin=float(robot.max_lin),
        max_ang=float(robot.max_ang),
        holonomic=bool(robot.holonomic),
    )


def reference_policy(name: str, robot, params: dict | None = None):
    """The reference policy ``name`` (one of :data:`REFERENCES`) for ``robot``; ``params``: ``ReactiveParams``
    overrides of a reactive one (``eval.py checkpoint=reactive 'reference={scan_memory_s:1.0}'``)."""
    makers = {
        STRAIGHT: StraightPolicy.for_robot,
        GOAL_ONLY: GoalOnlyPolicy.for_robot,
        REACTIVE: ReactivePolicy.for_robot,
        REACTIVE_FORWARD: partial(ReactivePolicy.for_robot, search="ahead"),
        REACTIVE_FARTHEST: partial(ReactivePolicy.for_robot, search="farthest"),
        PLANNER: PlannerPolicy.for_robot,
    }
    if name not in makers:
        raise ValueError(f"unknown reference policy {name!r}; known: {list(REFERENCES)}")
    if not params:
        return makers[name](robot)
    if name not in (REACTIVE, REACTIVE_FORWARD, REACTIVE_FARTHEST):
        raise ValueError(f"reference policy {name!r} has no parameters; got {params!r}")
    return makers[name](robot, overrides=dict(params))


def _output(full: np.ndarray, settings: RunnerSettings, target: np.ndarray | None = None) -> RunnerOutput:
    full = np.asarray(full, np.float32)
    return RunnerOutput(
        waypoints=full[: settings.execute], full=full, stop=False, reason="ok", latency_ms=0.0, target=target
    )


def _seen_target(target, box, depth: np.ndarray, settings: RunnerSettings) -> np.ndarray | None:
    """The target given, else the detector's box located in the depth (as the runner's ``locate``), else None."""
    if target is None and box is not None:
        est = target_from_box(box, depth, settings.camera.scaled(depth.shape[1], depth.shape[0]))
        target = None if est is None else est.position
    return target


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
        return cls(reference_settings(robot, rate_hz, image_size))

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
        return _output(full, s)


class GoalOnlyPolicy:
    """Plans straight at the target, ``beta`` metres a frame, stopping ``stop_distance`` short of it; no avoidance.

    The target is the one detected now (a body-frame position, or the detector's box located in the depth), else
    the last one seen, kept in the odometry frame; straight ahead while none has been seen.

    Args:
        settings: deployment settings (horizon, execute, beta, camera).
        stop_distance: how far short of the target the plan ends (m).
    """

    name = GOAL_ONLY

    def __init__(self, settings: RunnerSettings, stop_distance: float = 0.6):
        self.settings, self.stop_distance = settings, float(stop_distance)
        self.reset()

    @classmethod
    def for_robot(cls, robot, rate_hz: float = 10.0, image_size: tuple[int, int] = (96, 96)) -> GoalOnlyPolicy:
        """The goal-only policy of ``robot`` (a ``RobotSpec``) at the given camera rate and resolution."""
        return cls(reference_settings(robot, rate_hz, image_size))

    def reset(self) -> None:
        """Forgets the last seen target."""
        self._last: np.ndarray | None = None  # (2,) odometry frame

    def step(
        self,
        depth: np.ndarray,
        stamp: float,
        target: np.ndarray | None = None,
        box: np.ndarray | None = None,
        odom: np.ndarray | None = None,
        **_: object,
    ) -> RunnerOutput:
        """Plans from the target (or box) and odometry; the depth is used only to locate a box.

        Returns:
            ``RunnerOutput`` whose ``full`` (horizon, 3) runs along the bearing of the target, ``beta`` apart,
            ending ``stop_distance`` short of it (heading: that bearing).
        """
        s = self.settings
        pose = np.zeros(3) if odom is None else np.asarray(odom, dtype=np.float64)
        target = _seen_target(target, box, np.asarray(depth, dtype=np.float32), s)
        if target is not None:
            self._last = to_world(pose, np.asarray(target, dtype=np.float64))
        goal = to_body(pose, self._last) if self._last is not None else np.array([s.beta * s.horizon, 0.0])
        dist, bearing = float(np.hypot(*goal)), float(np.arctan2(goal[1], goal[0]))
        reach = max(0.0, dist - self.stop_distance) if self._last is not None else dist
        along = np.minimum(s.beta * np.arange(1, s.horizon + 1), reach)
        full = np.stack([along * np.cos(bearing), along * np.sin(bearing), np.full(s.horizon, bearing)], axis=1)
        return _output(full, s, None if target is None else np.asarray(target, np.float32))


class ReactivePolicy:
    """The reactive controller behind the runner's interface (the classical row).

    Args:
        settings: deployment settings (camera, rate, horizon, execute).
        params: the controller's parameters (footprint, speeds).
        camera_height, camera_pitch: the robot's camera mounting.
    """

    name = REACTIVE

    def __init__(
        self, settings: RunnerSettings, params: ReactiveParams, camera_height: float, camera_pitch: float = 0.0
    ):
        self.settings = settings
        self.controller = ReactiveController(params, settings.camera, camera_height, camera_pitch)

    @classmethod
    def for_robot(
        cls,
        robot,
        rate_hz: float = 10.0,
        image_size: tuple[int, int] = (96, 96),
        search: str = "kept",
        overrides: dict | None = None,
    ) -> ReactivePolicy:
        """The controller sized for ``robot``: its footprint, maximum speed and yaw rate, its camera mounting
        (``search``: ``ReactiveParams.search``; "ahead" is the ``reactive_forward`` row, "farthest" the
        ``reactive_farthest`` one; ``overrides``: other ``ReactiveParams`` fields, e.g. ``scan_memory_s``)."""
        settings = reference_settings(robot, rate_hz, image_size)
        fields = {
            "radius": float(robot.radius),
            "max_speed": float(robot.max_lin),
            "max_yaw_rate": float(robot.max_ang),
            "horizon": settings.horizon,
            "dt": settings.frame_dt,
            "search": search,
        }
        known = {f.name for f in dataclasses.fields(ReactiveParams)} - {"horizon", "dt"}
        unknown = sorted(set(overrides or {}) - known)
        if unknown:
            raise ValueError(f"reactive reference: unknown parameters {unknown}; known: {sorted(known)}")
        params = ReactiveParams(**{**fields, **(overrides or {})})
        return cls(settings, params, float(robot.camera_height), float(robot.camera_pitch))

    def reset(self) -> None:
        """Forgets the remembered scan points and target."""
        self.controller.reset()

    def step(
        self,
        depth: np.ndarray,
        stamp: float,
        target: np.ndarray | None = None,
        box: np.ndarray | None = None,
        odom: np.ndarray | None = None,
        **_: object,
    ) -> RunnerOutput:
        """Plans from a depth frame (metres, at the settings' camera resolution), a target or a box, odometry."""
        depth = np.asarray(depth, dtype=np.float32)
        target = _seen_target(target, box, depth, self.settings)
        plan = self.controller.step(depth, float(stamp), target, odom)
        return _output(plan.waypoints, self.settings, None if target is None else np.asarray(target, np.float32))


class PlannerPolicy:
    """Privileged: the simulator's shortest path to the human's true position, replanned every ``replan`` frames.

    Args:
        settings: deployment settings (horizon, execute, rate).
        radius: the footprint inflation of the plan (robot radius + margin), m.
        speed: the speed along the path (m/s).
        replan: frames between plans (and whenever the path runs out).
    """

    name = PLANNER

    def __init__(self, settings: RunnerSettings, radius: float, speed: float, replan: int = 5):
        self.settings, self.radius, self.speed, self.replan = settings, radius, speed, replan
        self.env = None
        self.reset()

    @classmethod
    def for_robot(cls, robot, rate_hz: float = 10.0, image_size: tuple[int, int] = (96, 96)) -> PlannerPolicy:
        """A plan inflated by the robot's radius + 5 cm, followed at 80 % of its maximum speed."""
        return cls(reference_settings(robot, rate_hz, image_size), robot.radius + 0.05, 0.8 * robot.max_lin)

    def attach(self, env) -> None:
        """Gives the policy the environment it drives in (a ``NavEnv`` just reset): its world and true pose."""
        self.env = env

    def reset(self) -> None:
        """Forgets the path."""
        self._path, self._frame = None, 0

    def step(self, depth: np.ndarray, stamp: float, **_: object) -> RunnerOutput:
        """The next ``horizon`` points of the path, in the body frame of the robot's true pose."""
        if self.env is None:
            raise RuntimeError("PlannerPolicy is privileged: attach(env) before step()")
        s, env = self.settings, self.env
        here = env.pose[:2]
        if self._path is None or self._frame % self.replan == 0:
            path = plan_path(env.world, here, env.world.target_xy, self.radius, 0.1, 0.8)
            if path is not None:
                self._path = resample_path(smooth_path(env.world, path, self.radius), self.speed * s.frame_dt)
        self._frame += 1
        if self._path is None:
            return _output(np.zeros((s.horizon, 3)), s)
        i = int(np.argmin(np.hypot(*(self._path - here).T)))
        seg = self._path[i + 1 : i + 1 + s.horizon] if i + 1 < len(self._path) else self._path[-1:]
        seg = np.vstack([seg, np.repeat(seg[-1:], s.horizon - len(seg), axis=0)])
        xy = to_body(env.pose, seg)
        steps = np.diff(np.vstack([np.zeros(2), xy]), axis=0)
        yaw = np.arctan2(steps[:, 1], steps[:, 0])
        for k in range(len(yaw)):  # hold the heading where the path has ended
            if np.hypot(*steps[k]) < 1e-3:
                yaw[k] = yaw[k - 1] if k else 0.0
        return _output(np.column_stack([xy, yaw]), s)
