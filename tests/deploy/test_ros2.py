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


def test_twist_stamped_carries_the_command_the_frame_and_the_stamp():
    cmd = np.array([0.5, -0.1, 0.2])
    msg = messages.command_to_twist_stamped(cmd, 7.25, "base_link", types)
    assert msg.header.frame_id == "base_link" and (msg.header.stamp.sec, msg.header.stamp.nanosec) == (7, 250_000_000)
    assert (msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z) == (0.5, -0.1, 0.2)
    assert (msg.twist.linear.z, msg.twist.angular.x, msg.twist.angular.y) == (0.0, 0.0, 0.0)
    TS.serialize_cdr(msg, "geometry_msgs/msg/TwistStamped")  # every field is set, with its ROS type


def test_sensor_messages_built_here_decode_to_what_they_were_built_from():
    """The builders the sample bag is written with are the inverses of the decoders the node and the importer use."""
    from viden.camera import Intrinsics
    from viden.data.importers import rosmsg

    mm = np.array([[0, 1500, 9999], [2000, 65535, 7]], np.uint16)
    img = TS.deserialize_cdr(TS.serialize_cdr(messages.depth_to_image(mm, 3.5, "cam", types), "sensor_msgs/msg/Image"),
                             "sensor_msgs/msg/Image")  # fmt: skip
    assert (img.encoding, img.step, img.header.frame_id) == ("16UC1", 6, "cam")
    np.testing.assert_array_equal(rosmsg.depth_mm(img, 10.0), mm)
    np.testing.assert_allclose(messages.image_to_depth(img), [[0.0, 1.5, 9.999], [2.0, 10.0, 0.007]], atol=1e-6)
    with pytest.raises(ValueError, match=r"depth of shape \(2, 2, 2\), expected \(H, W\)"):
        messages.depth_to_image(np.zeros((2, 2, 2), np.uint16), 0.0, "cam", types)

    cam = Intrinsics.zed_mini(96, 96)
    info = messages.intrinsics_to_camera_info(cam, 3.5, "cam", types)
    assert rosmsg.intrinsics_of(info, cam.max_depth) == cam

    odom = messages.pose_to_odometry(np.array([1.0, -2.0, 2.5]), 3.5, "odom", "base_link", types)
    TS.serialize_cdr(odom, "nav_msgs/msg/Odometry")
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    np.testing.assert_allclose(messages.odometry_to_pose(odom), [1.0, -2.0, 2.5])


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


def test_detections_built_here_decode_to_their_boxes():
    from viden.data.importers.rosmsg import detections_of, register_vision_msgs

    register_vision_msgs(TS)
    boxes = [(np.array([10.0, 20.0, 30.0, 60.0]), 0.6, "person"), (np.array([1.0, 2.0, 5.0, 4.0]), 0.9, "chair")]
    msg = messages.boxes_to_detections(boxes, 4.0, "cam", types)
    msg = TS.deserialize_cdr(
        TS.serialize_cdr(msg, "vision_msgs/msg/Detection2DArray"), "vision_msgs/msg/Detection2DArray"
    )
    decoded = detections_of(msg)
    assert [(d[1], d[2]) for d in decoded] == [(0.6, "person"), (0.9, "chair")]
    np.testing.assert_allclose(decoded[0][0], boxes[0][0])
    np.testing.assert_allclose(messages.detection_to_box(msg, "person"), [10.0, 20.0, 30.0, 60.0])
    empty = messages.boxes_to_detections([], 4.0, "cam", types)
    assert len(empty.detections) == 0 and messages.detection_to_box(empty) is None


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


def test_every_parameter_is_declared_with_a_ros_type():
    """ROS 2 types a parameter by its default: only str, int and bool defaults here (no float, no None)."""
    from viden.deploy.ros2 import PARAMETERS

    assert {type(v) for v in PARAMETERS.values()} <= {str, int, bool}
    assert PARAMETERS["twist_stamped"] is False and PARAMETERS["qos_reliability"] == "best_effort"


def test_qos_settings_read_the_parameters_and_name_a_bad_value():
    from viden.deploy.ros2 import PARAMETERS, qos_settings

    assert qos_settings(PARAMETERS["qos_reliability"], PARAMETERS["qos_depth"]) == {
        "reliability": "best_effort",
        "depth": 1,
    }
    assert qos_settings("reliable", 5) == {"reliability": "reliable", "depth": 5}
    with pytest.raises(
        ValueError, match=r"qos_reliability: 'sensor_data', expected one of \('best_effort', 'reliable'\)"
    ):
        qos_settings("sensor_data", 1)
    for bad in (0, True, 2.0):
        with pytest.raises(ValueError, match=r"ROS 2 parameter qos_depth: .* expected an integer >= 1"):
            qos_settings("reliable", bad)


def test_the_deploy_page_lists_every_parameter_with_its_default():
    import re
    from pathlib import Path

    from viden.deploy.ros2 import PARAMETERS

    page = (Path(__file__).resolve().parents[2] / "docs" / "deploy.md").read_text()
    section = page[page.index("### Parameters") :]
    rows = {}
    for names, defaults in re.findall(r"^\| (`[^|]+`) \| (`[^|]*`) \|", section, flags=re.M):
        for name, default in zip(re.findall(r"`([^`]+)`", names), re.findall(r"`([^`]*)`", defaults)):
            rows[name] = default

    def shown(value) -> str:
        return '""' if value == "" else str(value).lower() if isinstance(value, bool) else str(value)

    assert rows == {k: shown(v) for k, v in PARAMETERS.items()}
