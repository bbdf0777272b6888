"""ROS bag importer: ROS 1 ``.bag``, ROS 2 sqlite3 and mcap bags -> demos (via ``rosbags``' AnyReader).

Synchronisation at ``rate_hz`` (default 10 Hz): a time grid ``t0 + k / rate`` spans the overlap of the depth
and odometry streams; each grid time takes the nearest depth frame within ``tolerance_s`` (default half a
period) and a depth frame is used at most once, so a slower depth stream gives fewer frames, never
duplicates. A frame's stamp is its depth message's header stamp. Odometry is interpolated at each stamp
(linear in x, y; shortest arc in yaw) and expressed w.r.t. the demo's first pose (``geometry.se2_relative``).
RGB, detections and target points take the nearest message within the tolerance (else: none / unseen).

Detections (vision_msgs/Detection2DArray; boxes in the pixels of the RGB image when an RGB topic is given,
else of the depth image) become targets through :func:`viden.demos.target.target_from_box` on the
full-resolution depth frame; a geometry_msgs/PointStamped target is taken as is (see ``rosmsg.point_in_body``).

Intrinsics come from the first CameraInfo message, else from ``camera``; they are rescaled with the depth
when ``resize`` is given (nearest-neighbour resize, so invalid pixels are not blended into valid ones).
A bag without depth is refused unless ``allow_missing_depth`` (odometry inspection only: zero depth, the
grid spans the odometry, and the demo attribute ``depth_missing`` is True).
Depth is held in memory per demo as uint16 mm (T x H x W x 2 bytes); ``max_duration_s`` splits long bags.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from viden.camera import Intrinsics
from viden.data.importers import rosmsg
from viden.demofile.demo import Demo
from viden.geometry import se2_relative, wrap_angle

log = logging.getLogger(__name__)


class BagImportError(ValueError):
    """A bag cannot be imported as asked; the message names the bag, topic and what was expected."""


@dataclass(frozen=True)
class TopicMap:
    """Which topics of a bag hold what. Defaults are the ZED Mini wrapper's names (the paper's camera).

    Attributes:
        depth: sensor_msgs/Image (16UC1 mm / 32FC1 m) or CompressedImage (16-bit PNG / compressedDepth).
        odom: nav_msgs/Odometry (or a PoseStamped) of the camera.
        rgb: optional sensor_msgs/Image or CompressedImage.
        camera_info: optional sensor_msgs/CameraInfo of the depth image.
        detections: optional vision_msgs/Detection2DArray.
        target: optional geometry_msgs/PointStamped target position.
    """

    depth: str | None = "/zedm/zed_node/depth/depth_registered"
    odom: str = "/zedm/zed_node/odom"
    rgb: str | None = None
    camera_info: str | None = None
    detections: str | None = None
    target: str | None = None


def interpolate_poses(t_src: np.ndarray, poses: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Poses (x, y, yaw) at times ``t``: linear in x, y and along the shortest arc in yaw.

    Args:
        t_src: (N,) increasing stamps; poses: (N, 3); t: (T,) query stamps (clamped to the ends).
    """
    yaw = np.unwrap(poses[:, 2])
    out = np.stack([np.interp(t, t_src, poses[:, 0]), np.interp(t, t_src, poses[:, 1]), np.interp(t, t_src, yaw)], -1)
    out[:, 2] = wrap_angle(out[:, 2])
    return out


def _nearest_index(stamps: np.ndarray, t: np.ndarray) -> np.ndarray:
    """For each t, the index of the nearest of the sorted ``stamps`` (non-empty)."""
    j = np.clip(np.searchsorted(stamps, t), 1, len(stamps) - 1) if len(stamps) > 1 else np.zeros(len(t), int)
    if len(stamps) > 1:
        j = np.where(np.abs(stamps[j - 1] - t) <= np.abs(stamps[j] - t), j - 1, j)
    return j


def resample_indices(stamps: np.ndarray, t0: float, t1: float, rate_hz: float, tolerance_s: float) -> np.ndarray:
    """Indices into ``stamps`` (sorted) of the frames nearest the grid ``t0 + k / rate_hz`` <= t1, each once."""
    grid = t0 + np.arange(int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1) / rate_hz
    j = _nearest_index(stamps, grid)
    return np.unique(j[np.abs(stamps[j] - grid) <= tolerance_s])


def _nearest(stamps: np.ndarray, t: np.ndarray, tolerance_s: float) -> np.ndarray:
    """For each t, the index of the nearest of the sorted ``stamps`` within tolerance, else -1."""
    if len(stamps) == 0:
        return np.full(len(t), -1)
    j = _nearest_index(stamps, t)
    return np.where(np.abs(stamps[j] - t) <= tolerance_s, j, -1)


def _demo_id(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", name) or "bag"


class _Bag:
    """An open bag with helpers to list topics and read one topic's messages."""

    def __init__(self, path: Path):
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        if not path.exists():
            raise BagImportError(f"{path}: no such bag")
        self.path = path
        store = Stores.ROS1_NOETIC if path.suffix == ".bag" else Stores.ROS2_HUMBLE
        self.reader = AnyReader([path], default_typestore=get_typestore(store))
        try:
            self.reader.open()
        except Exception as e:  # rosbags raises its own error types for damaged or unknown files
            raise BagImportError(f"{path}: cannot open as a ROS 1/2 bag ({type(e).__name__}: {e})") from e
        rosmsg.register_vision_msgs(self.reader.typestore)
        self.is_ros2 = self.reader.is2
        self.topics = {c.topic: c.msgtype for c in self.reader.connections}

    def close(self) -> None:
        self.reader.close()

    def describe(self) -> str:
        return ", ".join(f"{t} ({m})" for t, m in sorted(self.topics.items())) or "none"

    def require(self, role: str, topic: str | None) -> None:
        if topic is not None and topic not in self.topics:
            raise BagImportError(f"{self.path}: {role} topic {topic!r} not in the bag; its topics: {self.describe()}")

    def raw(self, topic: str) -> Iterator[tuple[int, bytes, str]]:
        conns = [c for c in self.reader.connections if c.topic == topic]
        for conn, t_ns, data in self.reader.messages(connections=conns):
            yield t_ns, data, conn.msgtype

    def messages(self, topic: str) -> Iterator[tuple[float, object]]:
        """(header stamp in s, message) of every message of ``topic``."""
        for t_ns, data, msgtype in self.raw(topic):
            msg = self.reader.deserialize(data, msgtype)
            yield rosmsg.stamp_s(msg, t_ns), msg


def read_bag(
    path,
    topics: TopicMap,
    rate_hz: float = 10.0,
    camera: Intrinsics | None = None,
    resize: tuple[int, int] | None = None,
    tolerance_s: float | None = None,
    max_duration_s: float | None = None,
    allow_missing_depth: bool = False,
    task: str | None = None,
    environment: str = "unknown",
    target_label: str | None = None,
    max_depth: float = 10.0,
) -> tuple[Intrinsics, list[Demo]]:
    """Reads a bag into demos (one per bag, or one per ``max_duration_s`` piece).

    Args:
        path: ``.bag`` file (ROS 1) or ROS 2 bag folder / ``.db3`` / ``.mcap``.
        topics: the topic map.
        rate_hz: output frame rate.
        camera: intrinsics when the bag has no CameraInfo topic (at the bag's depth resolution).
        resize: (W, H) to resize depth (and intrinsics) to; None keeps the bag's resolution.
        tolerance_s: max |stamp difference| for nearest-message matching (default 0.5 / rate_hz).
        max_duration_s: split into demos of at most this duration.
        allow_missing_depth: import an odometry-only bag for inspection (zero depth, attr depth_missing).
        task: "target" / "explore"; default "target" when a detections or target topic is given.
        environment: the demos' environment attribute.
        target_label: keep only detections with this label (None: any); the best-scoring one is used.
        max_depth: depth clipping range of the intrinsics built from CameraInfo.

    Returns:
        (camera intrinsics of the stored depth, demos).
    """
    path = Path(path)
    tol = 0.5 / rate_hz if tolerance_s is None else float(tolerance_s)
    bag = _Bag(path)
    try:
        bag.require("odometry", topics.odom)
        for role in ("rgb", "camera_info", "detections", "target"):
            bag.require(role, getattr(topics, role))
        depth_missing = topics.depth is None or topics.depth not in bag.topics
        if depth_missing and not allow_missing_depth:
            bag.require("depth", topics.depth or "<none given>")
        odom = [(t, rosmsg.odom_xyyaw(m)) for t, m in bag.messages(topics.odom)]
        if len(odom) < 2:
            raise BagImportError(f"{path}: odometry topic {topics.odom!r} has {len(odom)} messages, expected >= 2")
        odom.sort(key=lambda x: x[0])
        t_odom = np.array([t for t, _ in odom])
        p_odom = np.array([p for _, p in odom], dtype=np.float64)

        if topics.camera_info is not None:
            _, info = next(bag.messages(topics.camera_info))
            cam_full = rosmsg.intrinsics_of(info, max_depth)
        elif camera is not None:
            cam_full = camera
        elif depth_missing:
            cam_full = Intrinsics.zed_mini(*(resize or (96, 96)), max_depth=max_depth)
        else:
            raise BagImportError(
                f"{path}: no camera_info topic given and no camera intrinsics; name the CameraInfo topic "
                f"(topics: {bag.describe()}) or give the intrinsics"
            )
        cam = cam_full.scaled(*resize) if resize is not None else cam_full

        if depth_missing:
            log.warning("%s: no depth topic %r; importing odometry only (zero depth)", path, topics.depth)
            stamps = t_odom[0] + np.arange(int(np.floor((t_odom[-1] - t_odom[0]) * rate_hz + 1e-9)) + 1) / rate_hz
            depth = np.zeros((len(stamps), cam.height, cam.width), np.uint16)
            full_depth = None
        else:
            stamps, depth, full_depth = _read_depth(bag, topics, t_odom, rate_hz, tol, cam_full, resize, max_depth)
        T = len(stamps)
        poses = interpolate_poses(t_odom, p_odom, stamps)
        target = np.full((T, 2), np.nan, np.float32)
        visible = np.zeros(T, bool)
        bbox = None
        rgb = None
        if topics.rgb is not None:
            rgb, rgb_size = _read_nearest(bag, topics.rgb, stamps, tol, rosmsg.rgb_image)
        if topics.detections is not None:
            box_size = rgb_size if topics.rgb is not None else None
            bbox = np.full((T, 4), np.nan, np.float32)
            _targets_from_detections(
                bag,
                topics.detections,
                stamps,
                tol,
                full_depth,
                cam_full,
                cam,
                box_size,
                target_label,
                target,
                visible,
                bbox,
            )
        if topics.target is not None:
            pts = [(t, rosmsg.point_in_body(m)) for t, m in bag.messages(topics.target)]
            t_pts = np.array([t for t, _ in pts])
            for i, j in enumerate(_nearest(t_pts, stamps, tol)):
                if j >= 0:
                    target[i], visible[i] = pts[j][1], True
    finally:
        bag.close()

    has_target = topics.detections is not None or topics.target is not None
    task = task or ("target" if has_target else "explore")
    pieces = _split(stamps, max_duration_s)
    demos = []
    for k, sl in enumerate(pieces):
        demos.append(
            Demo(
                demo_id=_demo_id(path.stem if path.is_file() else path.name) + (f"_{k:03d}" if len(pieces) > 1 else ""),
                depth=depth[sl],
                pose=se2_relative(poses[sl][0], poses[sl]),
                target=target[sl],
                target_visible=visible[sl],
                stamp=stamps[sl],
                task=task,
                environment=environment,
                source=f"rosbag:{path.name}",
                rgb=None if rgb is None else rgb[sl],
                bbox=None if bbox is None else bbox[sl],
                attrs={"depth_missing": bool(depth_missing)},
            )
        )
    return cam, demos


def _split(stamps: np.ndarray, max_duration_s: float | None) -> list[slice]:
    if max_duration_s is None or len(stamps) == 0:
        return [slice(0, len(stamps))]
    piece = np.floor((stamps - stamps[0]) / max_duration_s).astype(int)
    return [slice(int(a), int(b)) for a, b in zip(*_runs(piece))]


def _runs(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    edges = np.flatnonzero(np.diff(labels)) + 1
    return np.r_[0, edges], np.r_[edges, len(labels)]


def _read_depth(bag, topics, t_odom, rate_hz, tol, cam_full, resize, max_depth):
    """Two passes over the depth topic: header stamps from the raw bytes, then decode only the chosen frames."""
    raw_stamps = np.array([rosmsg.raw_header_stamp_s(d, bag.is_ros2, t) for t, d, _ in bag.raw(topics.depth)])
    if raw_stamps.size == 0:
        raise BagImportError(f"{bag.path}: depth topic {topics.depth!r} has no messages")
    order = np.argsort(raw_stamps, kind="stable")
    sorted_stamps = raw_stamps[order]
    t0, t1 = max(sorted_stamps[0], t_odom[0]), min(sorted_stamps[-1], t_odom[-1])
    if t1 < t0:
        raise BagImportError(
            f"{bag.path}: depth ({topics.depth!r}) and odometry ({topics.odom!r}) do not overlap in time"
        )
    chosen = order[resample_indices(sorted_stamps, t0, t1, rate_hz, tol)]  # message numbers, by stamp
    slot = {int(m): i for i, m in enumerate(chosen)}
    stamps = raw_stamps[chosen]
    H, W = (resize[1], resize[0]) if resize is not None else (cam_full.height, cam_full.width)
    depth = np.zeros((len(stamps), H, W), np.uint16)
    full = np.zeros((len(stamps), cam_full.height, cam_full.width), np.uint16) if topics.detections else None
    for m, (_, data, msgtype) in enumerate(bag.raw(topics.depth)):
        i = slot.get(m)
        if i is None:
            continue
        mm = rosmsg.depth_mm(bag.reader.deserialize(data, msgtype), max_depth)
        if mm.shape != (cam_full.height, cam_full.width):
            raise BagImportError(
                f"{bag.path}: depth frame {m} of {topics.depth!r} is {mm.shape[1]}x{mm.shape[0]}, the camera "
                f"intrinsics are {cam_full.width}x{cam_full.height}"
            )
        if full is not None:
            full[i] = mm
        depth[i] = cv2.resize(mm, (W, H), interpolation=cv2.INTER_NEAREST) if resize is not None else mm
    keep = np.r_[True, np.diff(stamps) > 0]  # two messages with one stamp: keep the first
    return stamps[keep], depth[keep], None if full is None else full[keep]


def _read_nearest(bag, topic, stamps, tol, decode):
    msgs = [(t, m) for t, m in bag.messages(topic)]
    t_msg = np.array([t for t, _ in msgs])
    idx = _nearest(t_msg, stamps, tol)
    frames = [decode(msgs[j][1]) if j >= 0 else None for j in idx]
    shape = next((f.shape for f in frames if f is not None), None)
    if shape is None:
        raise BagImportError(f"{bag.path}: no {topic!r} message within {tol} s of any depth frame")
    out = np.zeros((len(stamps), *shape), np.uint8)
    for i, f in enumerate(frames):
        if f is not None:
            out[i] = f
    return out, (shape[1], shape[0])


def _targets_from_detections(
    bag, topic, stamps, tol, full_depth, cam_full, cam, box_size, label, target, visible, bbox
):
    from viden.demos.target import scale_box, target_from_box

    dets = [(t, rosmsg.detections_of(m)) for t, m in bag.messages(topic)]
    t_det = np.array([t for t, _ in dets])
    for i, j in enumerate(_nearest(t_det, stamps, tol)):
        if j < 0:
            continue
        hits = [d for d in dets[j][1] if label is None or d[2] == label]
        if not hits:
            continue
        box = max(hits, key=lambda d: d[1])[0]
        box_full = scale_box(box, box_size, (cam_full.width, cam_full.height)) if box_size else box
        bbox[i] = scale_box(box_full, (cam_full.width, cam_full.height), (cam.width, cam.height))
        if full_depth is not None:
            est = target_from_box(box_full, full_depth[i].astype(np.float32) / 1000.0, cam_full)
            if est is not None:
                target[i], visible[i] = est.position, True


def import_bag(path, out, topics: TopicMap, append: bool = False, overwrite: bool = False, **kwargs) -> int:
    """Reads a bag (see :func:`read_bag` for the options) and writes its demos to the demo file ``out``.

    Args:
        path: the bag; out: the demo file to write; topics: which topics hold what.
        append: add the demos to an existing ``out``.
        overwrite: replace an existing ``out`` (else an existing file is refused before the bag is read).

    Returns:
        The number of frames written.
    """
    from viden.demofile.file import DemoWriter, check_out_path

    check_out_path(out, append, overwrite)  # before reading a large bag
    rate_hz = kwargs.get("rate_hz", 10.0)
    cam, demos = read_bag(path, topics, **kwargs)
    with DemoWriter(out, cam, rate_hz, source=f"rosbag:{Path(path).name}", append=append, overwrite=overwrite) as w:
        for d in demos:
            w.add(d)
        return w.frames_written
