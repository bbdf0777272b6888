"""Pure conversions between ROS messages and the runner's arrays (no rclpy; tested with ``rosbags`` types).

Decoding reuses the bag importer's (:mod:`viden.data.importers.rosmsg`), so a live robot and a replayed
bag see identical depth: ``16UC1`` / ``mono16`` millimetres or ``32FC1`` metres, non-finite and
non-positive pixels -> 0 (invalid), clipped at ``max_depth`` exactly as imported demonstrations are.
Building messages takes ``types``, a function from a type name (``"nav_msgs/msg/Path"``) to its class:
rclpy's generated classes on a robot, ``rosbags``' in tests; every field is passed by keyword, which
both accept. What the node publishes (Path, Twist, TwistStamped) is built from Python floats; the sensor
messages a recording holds (depth Image, CameraInfo, Odometry, Detection2DArray: the inverses of the
decoders, which the sample bag of :mod:`viden.deploy.sample` is written with) carry their array fields as
numpy arrays, as ``rosbags`` serialises them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from viden.camera import Intrinsics
from viden.data.importers import rosmsg

TypeLookup = Callable[[str], type]


def stamp_seconds(msg) -> float:
    """The header stamp of a message in seconds (ROS 1 secs/nsecs or ROS 2 sec/nanosec)."""
    return rosmsg.stamp_s(msg, 0)


def image_to_depth(msg, max_depth: float = 10.0) -> np.ndarray:
    """(H, W) float32 metres from a sensor_msgs/Image (16UC1, mono16, 32FC1) or compressed depth; 0 = invalid."""
    metres = rosmsg.depth_mm(msg, max_depth).astype(np.float32) * np.float32(1e-3)
    return np.minimum(metres, np.float32(max_depth))  # 16UC1 is not clipped by the decoder; the demo writer clips


def odometry_to_pose(msg) -> np.ndarray:
    """(3,) (x, y, yaw) of a nav_msgs/Odometry (or PoseStamped)."""
    return np.array(rosmsg.odom_xyyaw(msg), dtype=np.float64)


def detection_to_box(msg, label: str | None = None, min_score: float = 0.0) -> np.ndarray | None:
    """The best-scoring box (u_min, v_min, u_max, v_max) of a vision_msgs/Detection2DArray, or None.

    Args:
        msg: the detections.
        label: keep only this class id (e.g. "person"); None = any.
        min_score: drop weaker detections.
    """
    dets = [d for d in rosmsg.detections_of(msg) if (label is None or d[2] == label) and d[1] >= min_score]
    if not dets:
        return None
    return max(dets, key=lambda d: d[1])[0]


def point_to_target(msg) -> np.ndarray:
    """(2,) body-frame target of a geometry_msgs/PointStamped (optical frames are converted)."""
    return rosmsg.point_in_body(msg)


def _header(types: TypeLookup, stamp: float, frame_id: str):
    sec, nanosec = divmod(round(stamp * 1e9), 1_000_000_000)
    time_cls = types("builtin_interfaces/msg/Time")
    return types("std_msgs/msg/Header")(stamp=time_cls(sec=int(sec), nanosec=int(nanosec)), frame_id=frame_id)


def _pose(types: TypeLookup, x: float, y: float, yaw: float):
    point, quat = types("geometry_msgs/msg/Point"), types("geometry_msgs/msg/Quaternion")
    q = quat(x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2)))
    return types("geometry_msgs/msg/Pose")(position=point(x=float(x), y=float(y), z=0.0), orientation=q)


def waypoints_to_path(waypoints: np.ndarray, stamp: float, frame_id: str, types: TypeLookup):
    """A nav_msgs/Path of (k, 3) body-frame (x, y, yaw) waypoints, all stamped ``stamp`` in ``frame_id``."""
    stamped = types("geometry_msgs/msg/PoseStamped")
    poses = [
        stamped(header=_header(types, stamp, frame_id), pose=_pose(types, x, y, yaw))
        for x, y, yaw in np.asarray(waypoints, dtype=np.float64)
    ]
    return types("nav_msgs/msg/Path")(header=_header(types, stamp, frame_id), poses=poses)


def path_to_waypoints(msg) -> np.ndarray:
    """(k, 3) (x, y, yaw) of a nav_msgs/Path (the inverse of :func:`waypoints_to_path`)."""
    return np.array([[p.pose.position.x, p.pose.position.y, rosmsg.yaw_of(p.pose.orientation)] for p in msg.poses])


def command_to_twist(cmd: np.ndarray, types: TypeLookup):
    """A geometry_msgs/Twist of a (3,) (vx, vy, wz) body-frame command."""
    vec = types("geometry_msgs/msg/Vector3")
    vx, vy, wz = (float(c) for c in cmd)
    return types("geometry_msgs/msg/Twist")(linear=vec(x=vx, y=vy, z=0.0), angular=vec(x=0.0, y=0.0, z=wz))


def command_to_twist_stamped(cmd: np.ndarray, stamp: float, frame_id: str, types: TypeLookup):
    """A geometry_msgs/TwistStamped of a (3,) (vx, vy, wz) command in ``frame_id`` (what ROS 2 Jazzy's
    diff_drive_controller and nav2 take on ``cmd_vel`` by default)."""
    twist = command_to_twist(cmd, types)
    return types("geometry_msgs/msg/TwistStamped")(header=_header(types, stamp, frame_id), twist=twist)


def depth_to_image(depth_mm: np.ndarray, stamp: float, frame_id: str, types: TypeLookup):
    """A sensor_msgs/Image ``16UC1`` (millimetres, 0 = invalid; REP 118) of (H, W) uint16 depth."""
    mm = np.ascontiguousarray(depth_mm, dtype="<u2")
    if mm.ndim != 2:
        raise ValueError(f"depth_to_image: depth of shape {mm.shape}, expected (H, W) millimetres")
    h, w = mm.shape
    return types("sensor_msgs/msg/Image")(
        header=_header(types, stamp, frame_id), height=h, width=w, encoding="16UC1", is_bigendian=0, step=2 * w,
        data=mm.view(np.uint8).ravel(),
    )  # fmt: skip


def intrinsics_to_camera_info(camera: Intrinsics, stamp: float, frame_id: str, types: TypeLookup):
    """A sensor_msgs/CameraInfo of pinhole intrinsics without distortion (``rosmsg.intrinsics_of`` reads it back)."""
    k = np.array([camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0])
    p = np.array([camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    roi = types("sensor_msgs/msg/RegionOfInterest")(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return types("sensor_msgs/msg/CameraInfo")(
        header=_header(types, stamp, frame_id), height=camera.height, width=camera.width,
        distortion_model="plumb_bob", d=np.zeros(5), k=k, r=np.eye(3).ravel(), p=p, binning_x=0, binning_y=0,
        roi=roi,
    )  # fmt: skip


def pose_to_odometry(pose: np.ndarray, stamp: float, frame_id: str, child_frame_id: str, types: TypeLookup):
    """A nav_msgs/Odometry of a (3,) (x, y, yaw) pose of ``child_frame_id`` in ``frame_id``, zero twist and
    covariance (:func:`odometry_to_pose` reads it back)."""
    vec = types("geometry_msgs/msg/Vector3")
    zero = types("geometry_msgs/msg/Twist")(linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0))
    x, y, yaw = (float(v) for v in pose)
    return types("nav_msgs/msg/Odometry")(
        header=_header(types, stamp, frame_id), child_frame_id=child_frame_id,
        pose=types("geometry_msgs/msg/PoseWithCovariance")(pose=_pose(types, x, y, yaw), covariance=np.zeros(36)),
        twist=types("geometry_msgs/msg/TwistWithCovariance")(twist=zero, covariance=np.zeros(36)),
    )  # fmt: skip


def boxes_to_detections(boxes: list[tuple[np.ndarray, float, str]], stamp: float, frame_id: str, types: TypeLookup):
    """A vision_msgs/Detection2DArray (ROS 2 Humble+ layout) of (box (u_min, v_min, u_max, v_max) in pixels, score,
    class id) triples; an empty list gives an empty array, as a detector publishes for a frame without a person
    (:func:`detection_to_box` and ``rosmsg.detections_of`` read it back)."""
    header = _header(types, stamp, frame_id)
    dets = []
    for i, (box, score, label) in enumerate(boxes):
        u0, v0, u1, v1 = (float(c) for c in box)
        center = types("vision_msgs/msg/Pose2D")(
            position=types("vision_msgs/msg/Point2D")(x=(u0 + u1) / 2, y=(v0 + v1) / 2), theta=0.0
        )
        hyp = types("vision_msgs/msg/ObjectHypothesisWithPose")(
            hypothesis=types("vision_msgs/msg/ObjectHypothesis")(class_id=str(label), score=float(score)),
            pose=types("geometry_msgs/msg/PoseWithCovariance")(
                pose=_pose(types, 0.0, 0.0, 0.0), covariance=np.zeros(36)
            ),
        )
        bbox = types("vision_msgs/msg/BoundingBox2D")(center=center, size_x=u1 - u0, size_y=v1 - v0)
        dets.append(types("vision_msgs/msg/Detection2D")(header=header, results=[hyp], bbox=bbox, id=str(i)))
    return types("vision_msgs/msg/Detection2DArray")(header=header, detections=dets)
