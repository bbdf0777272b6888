"""ROS message conversions (built with rosbags' types, no ROS needed) and the node's loop without ROS."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from tests.deploy.conftest import tiny_policy, wall_depth
from viden.deploy import messages
from viden.deploy.ros2 import DeployLoop
from viden.deploy.runner import PolicyRunner
from viden.deploy.settings import settings_from_config

TS = get_typestore(Stores.ROS2_HUMBLE)


def types(name: str) -> type:
    return TS.types[name]


def header(stamp: float = 12.25, frame: str = "camera"):
    sec = int(stamp)
    return types("std_msgs/msg/Header")(
        stamp=types("builtin_interfaces/msg/Time")(sec=sec, nanosec=round((stamp - sec) * 1e9)), frame_id=frame
    )


def image(arr: np.ndarray, encoding: str):
    data = np.frombuffer(arr.tobytes(), np.uint8).copy()
    h, w = arr.shape
    return types("sensor_msgs/msg/Image")(
        header=header(), height=h, width=w, encoding=encoding, is_bigendian=0, step=w * arr.itemsize, data=data
    )


def test_depth_images_to_metres():
    mm = np.array([[0, 1500], [2000, 65535]], np.uint16)
    np.testing.assert_allclose(messages.image_to_depth(image(mm, "16UC1")), [[0.0, 1.5], [2.0, 10.0]])
    m = np.array([[np.nan, 1.25], [np.inf, -1.0]], np.float32)
    np.testing.assert_allclose(messages.image_to_depth(image(m, "32FC1")), [[0.0, 1.25], [0.0, 0.0]])
    assert messages.stamp_seconds(image(mm, "16UC1")) == pytest.approx(12.25)


def test_odometry_to_pose():
    point, quat = types("geometry_msgs/msg/Point"), types("geometry_msgs/msg/Quaternion")
    pose = types("geometry_msgs/msg/Pose")(
        position=point(x=1.0, y=-2.0, z=0.3), orientation=quat(x=0.0, y=0.0, z=np.sin(0.4), w=np.cos(0.4))
    )
    cov = types("geometry_msgs/msg/PoseWithCovariance")(pose=pose, covariance=np.zeros(36))
    vec = types("geometry_msgs/msg/Vector3")
    twist = types("geometry_msgs/msg/TwistWithCovariance")(
        twist=types("geometry_msgs/msg/Twist")(linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)),
        covariance=np.zeros(36),
    )
    odom = types("nav_msgs/msg/Odometry")(header=header(), child_frame_id="base", pose=cov, twist=twist)
    np.testing.assert_allclose(messages.odometry_to_pose(odom), [1.0, -2.0, 0.8])


def test_waypoints_to_path_and_back_and_twist():
    wp = np.array([[0.1, 0.0, 0.0], [0.2, 0.05, 0.3], [0.3, 0.1, -2.0]])
    path = messages.waypoints_to_path(wp, 3.5, "base_link", types)
    assert path.header.frame_id == "base_link" and (path.header.stamp.sec, path.header.stamp.nanosec) == (3, 5e8)
    np.testing.assert_allclose(messages.path_to_waypoints(path), wp, atol=1e-12)
    tw = messages.command_to_twist(np.array([0.5, -0.1, 0.2]), types)
    assert (tw.linear.x, tw.linear.y, tw.angular.z) == (0.5, -0.1, 0.2)


def test_detections_to_box():
    from viden.data.importers.rosmsg import register_vision_msgs

    register_vision_msgs(TS)
    T = TS.types

    def det(cx, cy, sx, sy, label, score):
        hyp = T["vision_msgs/msg/ObjectHypothesisWithPose"](
            hypothesis=T["vision_msgs/msg/ObjectHypothesis"](class_id=label, score=score),
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                ),
                covariance=np.zeros(36),
            ),
        )
        center = T["vision_msgs/msg/Pose2D"](position=T["vision_msgs/msg/Point2D"](x=cx, y=cy), theta=0.0)
        box = T["vision_msgs/msg/BoundingBox2D"](center=center, size_x=sx, size_y=sy)
        return T["vision_msgs/msg/Detection2D"](header=header(), results=[hyp], bbox=box, id="")

    msg = T["vision_msgs/msg/Detection2DArray"](
        header=header(), detections=[det(10, 10, 4, 6, "person", 0.6), det(20, 12, 2, 2, "person", 0.9),
                                     det(5, 5, 2, 2, "chair", 0.99)]
    )  # fmt: skip
    np.testing.assert_allclose(messages.detection_to_box(msg, "person"), [19, 11, 21, 13])
    assert messages.detection_to_box(msg, "dog") is None


@pytest.fixture
def loop(go2):
    settings = settings_from_config({}, tiny_policy().config, go2, timeout_ms=1e6)
    return DeployLoop(PolicyRunner.from_policy(tiny_policy(), settings), go2)


def test_loop_commands_stay_within_limits_and_stop(loop, go2):
    t = 0.0
    for i in range(5):
        loop.on_odometry(np.array([0.05 * i, 0.0, 0.0]))
        loop.on_detection(t, target=np.array([3.0, 1.0]))
        out = loop.on_depth(wall_depth(4.0), t, now=t)
        assert not out.stop
        for k in range(3):
            cmd = loop.command(t + k / 30)
            assert np.hypot(cmd[0], cmd[1]) <= go2.max_lin + 1e-9 and abs(cmd[2]) <= go2.max_ang + 1e-9
        t += 0.1
    bad = wall_depth(4.0)
    bad[0, 0] = np.nan
    assert loop.on_depth(bad, t, now=t).stop
    assert not loop.command(t).any()


def test_loop_stops_without_fresh_plans(loop):
    assert not loop.command(0.0).any()  # nothing planned yet
    loop.on_depth(wall_depth(4.0), 0.0, now=0.0)
    assert not loop.stopped
    assert not loop.command(1.0).any() and loop.stopped  # 1 s without a new frame > plan_timeout


def test_the_runner_parameter_reads_runner_settings():
    from viden.deploy.ros2 import runner_parameter
    from viden.deploy.settings import RunnerSettings

    over = runner_parameter("{monitor: {enabled: true, slowdown_ratio: 0.3}}", "go2")
    assert over == {"monitor": {"enabled": True, "slowdown_ratio": 0.3}, "robot": "go2"}
    assert RunnerSettings(**over).monitor.slowdown_ratio == 0.3
    assert runner_parameter("", "turtlebot3") == {"robot": "turtlebot3"}
    with pytest.raises(ValueError, match="ROS 2 parameter runner: expected a mapping"):
        runner_parameter("[1, 2]", "go2")
