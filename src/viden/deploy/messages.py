"""Pure conversions between ROS messages and the runner's arrays (no rclpy; tested with ``rosbags`` types).

Decoding reuses the bag importer's (:mod:`viden.data.importers.rosmsg`), so a live robot and a replayed
bag see identical depth: ``16UC1`` / ``mono16`` millimetres or ``32FC1`` metres, non-finite and
non-positive pixels -> 0 (invalid), clipped at ``max_depth`` exactly as imported demonstrations are.
Building messages takes ``types``, a function from a type name (``"nav_msgs/msg/Path"``) to its class:
rclpy's generated classes on a robot, ``rosbags``' in tests; every field is passed by keyword, which
both accept.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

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


def waypoints_to_path(waypoints: np.ndarray, stamp: float, frame_id: str, types: TypeLookup):
    """A nav_msgs/Path of (k, 3) body-frame (x, y, yaw) waypoints, all stamped ``stamp`` in ``frame_id``."""
    point, quat = types("geometry_msgs/msg/Point"), types("geometry_msgs/msg/Quaternion")
    pose_cls, stamped = types("geometry_msgs/msg/Pose"), types("geometry_msgs/msg/PoseStamped")
    poses = []
    for x, y, yaw in np.asarray(waypoints, dtype=np.float64):
        q = quat(x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2)))
        pose = pose_cls(position=point(x=float(x), y=float(y), z=0.0), orientation=q)
        poses.append(stamped(header=_header(types, stamp, frame_id), pose=pose))
    return types("nav_msgs/msg/Path")(header=_header(types, stamp, frame_id), poses=poses)


def path_to_waypoints(msg) -> np.ndarray:
    """(k, 3) (x, y, yaw) of a nav_msgs/Path (the inverse of :func:`waypoints_to_path`)."""
    return np.array([[p.pose.position.x, p.pose.position.y, rosmsg.yaw_of(p.pose.orientation)] for p in msg.poses])


def command_to_twist(cmd: np.ndarray, types: TypeLookup):
    """A geometry_msgs/Twist of a (3,) (vx, vy, wz) body-frame command."""
    vec = types("geometry_msgs/msg/Vector3")
    vx, vy, wz = (float(c) for c in cmd)
    return types("geometry_msgs/msg/Twist")(linear=vec(x=vx, y=vy, z=0.0), angular=vec(x=0.0, y=0.0, z=wz))
