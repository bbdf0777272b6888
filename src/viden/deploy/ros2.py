"""ROS 2 node: depth + detections + odometry in, nav_msgs/Path and geometry_msgs/Twist out.

    ros2 run viden_ros viden_runner --ros-args -p artifact:=<folder> -p robot:=go2
    ros2 launch viden_ros viden_runner.launch.py artifact:=<folder>      (the package in ``ros2/``)
    python -m viden.deploy.ros2 --ros-args -p artifact:=<folder>           (the same node, without a workspace)

Subscriptions: ``depth`` (sensor_msgs/Image 16UC1 / 32FC1), ``detections`` (vision_msgs/Detection2DArray,
boxes in the depth image's pixels unless ``rgb_width`` / ``rgb_height`` are set) or ``target``
(geometry_msgs/PointStamped), ``odom`` (nav_msgs/Odometry), each with the QoS of ``qos_reliability`` and
``qos_depth`` (:func:`qos_settings`). Each depth frame runs the policy runner and publishes its executed
trajectory on ``path``; a 30 Hz timer tracks it with the PD tracker and publishes ``cmd_vel``
(geometry_msgs/Twist, or TwistStamped with ``twist_stamped``). A runner stop, or no fresh plan for
``plan_timeout`` seconds, publishes zero velocity. :data:`PARAMETERS` lists every parameter and its default
(``ros2/config/viden_runner.yaml`` holds the same; docs/deploy.md#parameters describes them).
rclpy is imported only in :func:`main`; :class:`DeployLoop` holds all the logic and needs no ROS.
"""

from __future__ import annotations

import logging

import numpy as np

from viden.deploy.runner import PolicyRunner, RunnerOutput
from viden.deploy.safety import clip_twist

log = logging.getLogger(__name__)

NODE_NAME = "viden_policy"
PARAMETERS: dict[str, str | int | bool] = {  # name -> default; ROS 2 types each parameter by its default
    "artifact": "",  # the exported folder (deploy.py); required
    "backend": "onnx",  # onnx | openvino | torchscript
    "precision": "fp32",  # backend openvino: fp32 | bf16
    "robot": "go2",  # conf/robot/<name>.yaml: speed limits of the tracker and the commands
    "runner": "",  # YAML mapping of RunnerSettings overrides, e.g. "{monitor: {enabled: true}}"
    "threads": 2,
    "spin": True,
    "cpus": "",  # "0,1" pins the runner's threads
    "depth": "/camera/depth/image_rect_raw",
    "detections": "",  # vision_msgs/Detection2DArray topic ("" = none)
    "target": "",  # geometry_msgs/PointStamped topic ("" = none)
    "odom": "/odom",
    "label": "person",  # detection class followed ("" = any)
    "rgb_width": 0,  # size of the image the boxes refer to (0 = the depth image)
    "rgb_height": 0,
    "path": "viden/path",
    "cmd_vel": "/cmd_vel",
    "twist_stamped": False,  # publish geometry_msgs/TwistStamped instead of Twist
    "frame_id": "base_link",  # of the path and the stamped commands
    "qos_reliability": "best_effort",  # of the subscriptions: best_effort | reliable
    "qos_depth": 1,  # history depth of the subscriptions (the node uses the newest message of each)
}
QOS_RELIABILITY = ("best_effort", "reliable")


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


def qos_settings(reliability: str, depth: int) -> dict[str, str | int]:
    """The subscriptions' QoS of the node's ``qos_reliability`` and ``qos_depth`` parameters.

    ``best_effort`` (the default) receives from reliable and best-effort publishers alike (camera drivers
    publish either); ``reliable`` receives from reliable publishers only. The history keeps the last ``depth``
    messages; the node uses only the newest of each topic.

    Returns:
        {"reliability": one of :data:`QOS_RELIABILITY`, "depth": int >= 1}: the fields of rclpy's ``QoSProfile``.

    Raises:
        ValueError: naming the parameter and the value.
    """
    if reliability not in QOS_RELIABILITY:
        raise ValueError(f"ROS 2 parameter qos_reliability: {reliability!r}, expected one of {QOS_RELIABILITY}")
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise ValueError(f"ROS 2 parameter qos_depth: {depth!r}, expected an integer >= 1")
    return {"reliability": reliability, "depth": depth}


def main(args: list[str] | None = None) -> None:  # pragma: no cover - needs a ROS 2 installation
    """Runs the node with the parameters of :data:`PARAMETERS` (``ros2 run viden_ros viden_runner``)."""
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from viden.deploy import messages
    from viden.sim.robots import get_robot

    rclpy.init(args=args)
    node = Node(NODE_NAME)
    p = {k: node.declare_parameter(k, v).value for k, v in PARAMETERS.items()}
    qos = qos_settings(p["qos_reliability"], p["qos_depth"])
    sensor_qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=qos["depth"],
        reliability=getattr(ReliabilityPolicy, str(qos["reliability"]).upper()),
    )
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
    twist_type = "geometry_msgs/msg/TwistStamped" if p["twist_stamped"] else "geometry_msgs/msg/Twist"
    cmd_pub = node.create_publisher(rclpy_types(twist_type), p["cmd_vel"], 1)

    def now_s() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    def publish_command(cmd: np.ndarray) -> None:
        if p["twist_stamped"]:
            cmd_pub.publish(messages.command_to_twist_stamped(cmd, now_s(), p["frame_id"], rclpy_types))
        else:
            cmd_pub.publish(messages.command_to_twist(cmd, rclpy_types))

    def on_depth(msg) -> None:
        stamp = messages.stamp_seconds(msg)
        out = loop.on_depth(messages.image_to_depth(msg, max_depth), stamp, now=now_s(), rgb_size=rgb_size)
        path_pub.publish(messages.waypoints_to_path(out.waypoints, stamp, p["frame_id"], rclpy_types))
        if out.stop:
            node.get_logger().warning(f"stop: {out.reason}")
            publish_command(np.zeros(3))

    node.create_subscription(rclpy_types("sensor_msgs/msg/Image"), p["depth"], on_depth, sensor_qos)
    node.create_subscription(
        rclpy_types("nav_msgs/msg/Odometry"),
        p["odom"],
        lambda m: loop.on_odometry(messages.odometry_to_pose(m)),
        sensor_qos,
    )

    def on_detections(msg) -> None:
        loop.on_detection(messages.stamp_seconds(msg), box=messages.detection_to_box(msg, p["label"] or None))

    if p["detections"]:
        detections_type = rclpy_types("vision_msgs/msg/Detection2DArray")
        node.create_subscription(detections_type, p["detections"], on_detections, sensor_qos)
    if p["target"]:
        node.create_subscription(
            rclpy_types("geometry_msgs/msg/PointStamped"),
            p["target"],
            lambda m: loop.on_detection(messages.stamp_seconds(m), target=messages.point_to_target(m)),
            sensor_qos,
        )
    node.create_timer(loop.control_dt, lambda: publish_command(loop.command(now_s())))
    try:
        rclpy.spin(node)
    finally:
        publish_command(np.zeros(3))
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":  # pragma: no cover
    main()
