"""ROS 2 node: depth + detections + odometry in, nav_msgs/Path and geometry_msgs/Twist out.

    ros2 run ... python -m viden.deploy.ros2 --ros-args -p artifact:=<folder> -p robot:=go2

Subscriptions: ``depth`` (sensor_msgs/Image 16UC1 / 32FC1), ``detections`` (vision_msgs/Detection2DArray,
boxes in the depth image's pixels unless ``rgb_width`` / ``rgb_height`` are set) or ``target``
(geometry_msgs/PointStamped), ``odom`` (nav_msgs/Odometry). Each depth frame runs the policy runner and
publishes its executed trajectory on ``path``; a 30 Hz timer tracks it with the PD tracker and publishes
``cmd_vel``. A runner stop, or no fresh plan for ``plan_timeout`` seconds, publishes zero velocity.
rclpy is imported only in :func:`main`; :class:`DeployLoop` holds all the logic and needs no ROS.
"""

from __future__ import annotations

import logging

import numpy as np

from viden.deploy.runner import PolicyRunner, RunnerOutput
from viden.deploy.safety import clip_twist

log = logging.getLogger(__name__)


class DeployLoop:
    """Sensor callbacks -> runner steps -> tracked, limited velocity commands (no ROS inside).

    Args:
        runner: the policy runner.
        robot: ``viden.sim.robots.RobotSpec`` of the robot (limits of the tracker and of the commands).
        control_dt: period of :meth:`command` calls (s).
        detection_max_age: a detection further than this from the depth frame's stamp is ignored (s).
        plan_timeout: with no successful plan for this long, commands are zero (s).
    """

    def __init__(
        self,
        runner: PolicyRunner,
        robot,
        control_dt: float = 1.0 / 30.0,
        detection_max_age: float = 0.3,
        plan_timeout: float = 0.5,
    ):
        from viden.sim.controller import PDTracker

        self.runner, self.robot = runner, robot
        self.control_dt, self.detection_max_age, self.plan_timeout = control_dt, detection_max_age, plan_timeout
        self.tracker = PDTracker(robot, control_dt=control_dt, frame_dt=runner.settings.frame_dt)
        self.reset()

    def reset(self) -> None:
        self.runner.reset()
        self.tracker.reset()
        self.odom: np.ndarray | None = None
        self._dead_reckoned = np.zeros(3)
        self._detection: tuple[float, np.ndarray | None, np.ndarray | None] | None = None
        self._planned_at: float | None = None
        self.stopped = True

    def on_odometry(self, pose: np.ndarray) -> None:
        """(3,) odometry pose (x, y, yaw)."""
        self.odom = np.asarray(pose, dtype=np.float64)

    def on_detection(self, stamp: float, box: np.ndarray | None = None, target: np.ndarray | None = None) -> None:
        """The latest detection: a (4,) box in the depth image or a (2,) body-frame target (None = nothing seen)."""
        self._detection = (float(stamp), box, target)

    def _pose(self) -> np.ndarray:
        return self.odom if self.odom is not None else self._dead_reckoned

    def on_depth(self, depth: np.ndarray, stamp: float, now: float | None = None, **step_kwargs) -> RunnerOutput:
        """Runs the runner on a depth frame (metres) with the detection nearest in time; re-plans the tracker."""
        box = target = None
        if self._detection is not None and abs(self._detection[0] - stamp) <= self.detection_max_age:
            _, box, target = self._detection
        out = self.runner.step(depth, stamp, target=target, box=box, odom=self.odom, now=now, **step_kwargs)
        if out.stop:
            self.tracker.reset()
            self.stopped = True
        else:
            self._dead_reckoned = np.zeros(3)  # without odometry, track relative to this frame
            self.tracker.set_trajectory(out.waypoints, self._pose())
            self._planned_at = stamp if now is None else now
            self.stopped = False
        return out

    def command(self, now: float) -> np.ndarray:
        """(3,) (vx, vy, wz) for this control period: zeros when stopped or the last plan is too old."""
        from viden.sim.robots import integrate

        if self.stopped or self._planned_at is None or now - self._planned_at > self.plan_timeout:
            if not self.stopped:
                log.warning("no fresh plan for %.2f s: stopping", now - (self._planned_at or now))
                self.tracker.reset()
                self.stopped = True
            return np.zeros(3)
        r = self.robot
        cmd = clip_twist(self.tracker.command(self._pose()), r.max_lin, r.max_ang, r.holonomic)
        if self.odom is None:
            self._dead_reckoned = integrate(self._dead_reckoned, cmd, self.control_dt)
        return cmd


def rclpy_types(name: str) -> type:
    """The rclpy message class of a type name such as ``"nav_msgs/msg/Path"``."""
    import importlib

    pkg, sub, cls = name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), cls)


def runner_parameter(text: str, robot: str) -> dict:
    """The runner overrides of the node's ``runner`` parameter: a YAML mapping of ``RunnerSettings`` fields as
    in ``conf/runner`` (e.g. ``"{monitor: {enabled: true}}"``; candidates and selection are the artifact's,
    since its planner graph is exported for its number of candidates), plus the robot's name."""
    import yaml

    try:
        value = yaml.safe_load(text or "{}")
    except yaml.YAMLError as e:
        raise ValueError(f"ROS 2 parameter runner: not YAML ({e}): {text!r}") from e
    if not isinstance(value, dict):
        raise ValueError(f"ROS 2 parameter runner: expected a mapping of runner settings, got {text!r}")
    return {**value, "robot": robot}


def main(args: list[str] | None = None) -> None:  # pragma: no cover - needs a ROS 2 installation
    """Runs the node (parameters: artifact, backend (onnx, openvino, torchscript), precision (openvino: fp32 or
    bf16), robot, topics, label, rgb_width, rgb_height, threads, spin, cpus, runner)."""
    import rclpy
    from rclpy.node import Node

    from viden.deploy import messages
    from viden.sim.robots import get_robot

    rclpy.init(args=args)
    node = Node("viden_policy")
    p = {
        k: node.declare_parameter(k, v).value
        for k, v in dict(
            artifact="", backend="onnx", robot="go2", depth="/camera/depth/image_rect_raw", detections="",
            target="", odom="/odom", path="viden/path", cmd_vel="/cmd_vel", label="person", frame_id="base_link",
            rgb_width=0, rgb_height=0, threads=2, spin=True, cpus="", runner="", precision="fp32",
        ).items()
    }  # fmt: skip
    robot = get_robot(p["robot"])
    runner = PolicyRunner.from_artifact(
        p["artifact"],
        p["backend"],
        int(p["threads"]),
        bool(p["spin"]),
        runner_parameter(p["runner"], robot.name),  # e.g. "{monitor: {enabled: true}}"
        [c for c in str(p["cpus"]).split(",") if c.strip()] or None,  # "0,1" pins; "" does not
        precision=str(p["precision"]),  # backend openvino: fp32 or bf16
    )
    loop = DeployLoop(runner, robot)
    max_depth = runner.settings.max_depth
    rgb_size = (p["rgb_width"], p["rgb_height"]) if p["rgb_width"] else None
    path_pub = node.create_publisher(rclpy_types("nav_msgs/msg/Path"), p["path"], 1)
    cmd_pub = node.create_publisher(rclpy_types("geometry_msgs/msg/Twist"), p["cmd_vel"], 1)

    def now_s() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    def on_depth(msg) -> None:
        stamp = messages.stamp_seconds(msg)
        out = loop.on_depth(messages.image_to_depth(msg, max_depth), stamp, now=now_s(), rgb_size=rgb_size)
        path_pub.publish(messages.waypoints_to_path(out.waypoints, stamp, p["frame_id"], rclpy_types))
        if out.stop:
            node.get_logger().warning(f"stop: {out.reason}")
            cmd_pub.publish(messages.command_to_twist(np.zeros(3), rclpy_types))

    node.create_subscription(rclpy_types("sensor_msgs/msg/Image"), p["depth"], on_depth, 1)
    node.create_subscription(
        rclpy_types("nav_msgs/msg/Odometry"), p["odom"], lambda m: loop.on_odometry(messages.odometry_to_pose(m)), 10
    )

    def on_detections(msg) -> None:
        loop.on_detection(messages.stamp_seconds(msg), box=messages.detection_to_box(msg, p["label"] or None))

    if p["detections"]:
        node.create_subscription(rclpy_types("vision_msgs/msg/Detection2DArray"), p["detections"], on_detections, 10)
    if p["target"]:
        node.create_subscription(
            rclpy_types("geometry_msgs/msg/PointStamped"),
            p["target"],
            lambda m: loop.on_detection(messages.stamp_seconds(m), target=messages.point_to_target(m)),
            10,
        )
    node.create_timer(
        loop.control_dt, lambda: cmd_pub.publish(messages.command_to_twist(loop.command(now_s()), rclpy_types))
    )
    try:
        rclpy.spin(node)
    finally:
        cmd_pub.publish(messages.command_to_twist(np.zeros(3), rclpy_types))
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":  # pragma: no cover
    main()
