"""Decoding the ROS messages the bag importer reads: images, depth, camera info, odometry, detections.

Works on messages deserialised by ``rosbags`` from ROS 1 or ROS 2 bags (field names differ in case
between the two, e.g. CameraInfo ``K`` / ``k``; both are accepted). Depth conventions (REP 118):
``16UC1`` / ``mono16`` in millimetres, ``32FC1`` in metres; compressed depth is a 16-bit PNG, either plain
(``sensor_msgs/CompressedImage`` with format ``png``) or with image_transport's ``compressedDepth`` 12-byte
header (``int32 format; float32 depthQuantA, depthQuantB``), whose 32FC1 variant stores quantised inverse
depth ``d = A / (v - B)``.
"""

from __future__ import annotations

import math
import struct

import cv2
import numpy as np

from viden.camera import Intrinsics

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

# vision_msgs is not in rosbags' stock type stores; ROS 1 bags embed their definitions, ROS 2 bags may not.
VISION_MSGS_ROS2 = {
    "vision_msgs/msg/Point2D": "float64 x\nfloat64 y\n",
    "vision_msgs/msg/Pose2D": "vision_msgs/Point2D position\nfloat64 theta\n",
    "vision_msgs/msg/BoundingBox2D": "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n",
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose": (
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n"
    ),
    "vision_msgs/msg/Detection2D": (
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox2D bbox\nstring id\n"
    ),
    "vision_msgs/msg/Detection2DArray": "std_msgs/Header header\nvision_msgs/Detection2D[] detections\n",
}


class MessageError(ValueError):
    """A message cannot be decoded (unknown encoding, wrong size); the message names the field and value."""


def register_vision_msgs(typestore) -> None:
    """Adds the ROS 2 (Humble+) vision_msgs detection types to a rosbags typestore where missing."""
    from rosbags.typesys import get_types_from_msg

    typs = {}
    for name, text in VISION_MSGS_ROS2.items():
        if name not in typestore.fielddefs:
            typs.update(get_types_from_msg(text, name))
    if typs:
        typestore.register(typs)


def stamp_s(msg, fallback_ns: int) -> float:
    """The header stamp of ``msg`` in seconds, or the bag's receive time when the stamp is unset (0)."""
    header = getattr(msg, "header", None)
    if header is not None:
        st = header.stamp
        sec = getattr(st, "sec", None)
        sec = getattr(st, "secs", 0) if sec is None else sec
        nsec = getattr(st, "nanosec", None)
        nsec = getattr(st, "nsecs", 0) if nsec is None else nsec
        if sec or nsec:
            return sec + nsec * 1e-9
    return fallback_ns * 1e-9


def raw_header_stamp_s(raw: bytes | memoryview, is_ros2: bool, fallback_ns: int) -> float:
    """The header stamp read straight from serialised bytes of a message that starts with a std_msgs/Header.

    Lets the importer index a depth stream without deserialising every image. ROS 1: ``uint32 seq, uint32
    sec, uint32 nsec`` little endian; ROS 2 CDR: 4-byte encapsulation header, then ``int32 sec, uint32 nsec``.
    """
    raw = bytes(raw[:12])
    if is_ros2:
        endian = "<" if raw[1] == 1 else ">"
        sec, nsec = struct.unpack(endian + "iI", raw[4:12])
    else:
        sec, nsec = struct.unpack("<II", raw[4:12])
    return sec + nsec * 1e-9 if (sec or nsec) else fallback_ns * 1e-9


def yaw_of(q) -> float:
    """Yaw (rotation about z, ZYX Euler) of a geometry_msgs/Quaternion; exact for non-unit quaternions too."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), q.w * q.w + q.x * q.x - q.y * q.y - q.z * q.z)


def odom_xyyaw(msg) -> tuple[float, float, float]:
    """(x, y, yaw) of a nav_msgs/Odometry or geometry_msgs/PoseStamped (or PoseWithCovarianceStamped)."""
    pose = msg.pose
    pose = getattr(pose, "pose", pose)  # Odometry / PoseWithCovarianceStamped: pose.pose
    return float(pose.position.x), float(pose.position.y), yaw_of(pose.orientation)


def _image_array(msg, itemsize: int, channels: int, dtype: str) -> np.ndarray:
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if step < w * itemsize * channels or data.size < h * step:
        raise MessageError(
            f"image {w}x{h} {msg.encoding!r}: step {step} / {data.size} bytes, expected >= {w * itemsize * channels}"
        )
    rows = data[: h * step].reshape(h, step)[:, : w * itemsize * channels]
    endian = ">" if getattr(msg, "is_bigendian", 0) else "<"
    arr = np.ascontiguousarray(rows).view(endian + dtype if itemsize > 1 else dtype)
    return arr.reshape(h, w, channels) if channels > 1 else arr.reshape(h, w)


def depth_mm(msg, max_depth: float) -> np.ndarray:
    """(H, W) uint16 millimetres (0 = invalid) from a sensor_msgs/Image or CompressedImage depth message."""
    from viden.demofile.file import depth_to_mm

    if hasattr(msg, "encoding"):  # sensor_msgs/Image
        enc = msg.encoding
        if enc in ("16UC1", "mono16"):
            return _image_array(msg, 2, 1, "u2").astype(np.uint16)
        if enc == "32FC1":
            return depth_to_mm(_image_array(msg, 4, 1, "f4")[None], max_depth)[0]
        raise MessageError(f"depth image encoding {enc!r}, expected '16UC1', 'mono16' or '32FC1'")
    fmt = str(getattr(msg, "format", ""))
    data = bytes(np.asarray(msg.data, dtype=np.uint8))
    if data.startswith(PNG_MAGIC):
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None or img.dtype != np.uint16 or img.ndim != 2:
            raise MessageError(f"compressed depth ({fmt!r}) is not a single-channel 16-bit PNG")
        return img
    if data[12:20] == PNG_MAGIC:  # image_transport compressedDepth: ConfigHeader + PNG
        _, qa, qb = struct.unpack("<iff", data[:12])
        img = cv2.imdecode(np.frombuffer(data[12:], np.uint8), cv2.IMREAD_UNCHANGED)
        if img is None or img.dtype != np.uint16:
            raise MessageError(f"compressedDepth ({fmt!r}) payload is not a 16-bit PNG")
        if "32FC1" in fmt:
            v = img.astype(np.float64)
            with np.errstate(divide="ignore", invalid="ignore"):
                metres = np.where(v > 0, qa / (v - qb), 0.0)
            return depth_to_mm(metres[None], max_depth)[0]
        return img
    raise MessageError(f"compressed depth format {fmt!r}: expected a 16-bit PNG (plain or compressedDepth)")


def rgb_image(msg) -> np.ndarray:
    """(H, W, 3) uint8 RGB from a sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8, mono8) or CompressedImage."""
    if hasattr(msg, "encoding"):
        enc = msg.encoding
        n = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}.get(enc)
        if n is None:
            raise MessageError(f"rgb image encoding {enc!r}, expected rgb8, bgr8, rgba8, bgra8 or mono8")
        img = _image_array(msg, 1, n, "u1")
        if enc == "mono8":
            return np.repeat(img[..., None], 3, axis=2)
        img = img[..., :3]
        return np.ascontiguousarray(img[..., ::-1] if enc.startswith("bgr") else img)
    img = cv2.imdecode(np.frombuffer(bytes(np.asarray(msg.data, dtype=np.uint8)), np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise MessageError(f"compressed rgb image ({msg.format!r}) cannot be decoded")
    return np.ascontiguousarray(img[..., ::-1])


def intrinsics_of(msg, max_depth: float) -> Intrinsics:
    """Intrinsics from a sensor_msgs/CameraInfo (ROS 1 ``K`` or ROS 2 ``k``)."""
    K = np.asarray(getattr(msg, "k", None) if hasattr(msg, "k") else msg.K, dtype=np.float64).reshape(3, 3)
    return Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], int(msg.width), int(msg.height), max_depth)


def detections_of(msg) -> list[tuple[np.ndarray, float, str]]:
    """(box (u_min, v_min, u_max, v_max), score, label) of each detection in a vision_msgs/Detection2DArray.

    Accepts both the ROS 1 (``bbox.center.x``, ``results[i].id/score``) and the ROS 2
    (``bbox.center.position.x``, ``results[i].hypothesis.class_id/score``) layouts.
    """
    out = []
    for det in msg.detections:
        c = det.bbox.center
        pos = getattr(c, "position", c)
        cx, cy, sx, sy = float(pos.x), float(pos.y), float(det.bbox.size_x), float(det.bbox.size_y)
        score, label = 1.0, ""
        if len(det.results):
            best = max(det.results, key=lambda r: getattr(r, "hypothesis", r).score)
            hyp = getattr(best, "hypothesis", best)
            score = float(hyp.score)
            label = str(getattr(hyp, "class_id", getattr(hyp, "id", "")))
        out.append((np.array([cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2]), score, label))
    return out


def point_in_body(msg) -> np.ndarray:
    """(2,) body-frame (x forward, y left) target of a geometry_msgs/PointStamped.

    A point in an optical frame (``frame_id`` containing "optical": x right, y down, z forward) is turned
    into the body frame (x = z, y = -x); any other frame is taken as REP-103 body axes already.
    """
    p = msg.point
    if "optical" in str(msg.header.frame_id):
        return np.array([p.z, -p.x], dtype=np.float64)
    return np.array([p.x, p.y], dtype=np.float64)
