"""Importers on real recordings: ViDEN authors' folders, a real ROS 1 odometry bag, bags made from real frames."""

from __future__ import annotations

import struct

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from viden.camera import Intrinsics
from viden.data.importers.rosbag import BagImportError, TopicMap, import_bag, interpolate_poses, read_bag
from viden.demofile.file import DemoFile
from viden.geometry import se2_relative

pytestmark = pytest.mark.realdata

HUSKY_ODOM = "/husky_velocity_controller/odom"
KINECT = Intrinsics(518.0, 519.0, 325.5, 253.5, 640, 480)


def test_interpolate_poses_shortest_arc():
    t = np.array([0.0, 1.0])
    poses = np.array([[0.0, 0.0, 3.0], [2.0, -2.0, -3.0]])  # +3 rad to -3 rad: the short way crosses pi
    out = interpolate_poses(t, poses, np.array([0.5]))
    np.testing.assert_allclose(out[0, :2], [1.0, -1.0])
    assert abs(abs(out[0, 2]) - np.pi) < 1e-9


def test_husky_odometry_bag(realdata, tmp_path):
    from rosbags.highlevel import AnyReader

    bag = realdata / "husky_odometry_bag" / "test1.bag"
    topics = TopicMap(depth=None, odom=HUSKY_ODOM)
    with pytest.raises(BagImportError, match=r"depth topic .* not in the bag; its topics: /fix .*/imu/data"):
        read_bag(bag, TopicMap(depth="/camera/depth", odom=HUSKY_ODOM))
    out = tmp_path / "husky.h5"
    frames = import_bag(bag, out, topics, allow_missing_depth=True)
    # hand-read the recorded odometry: header stamps, x, y and the yaw of the quaternion
    with AnyReader([bag]) as r:
        conns = [c for c in r.connections if c.topic == HUSKY_ODOM]
        recs = []
        for c, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            q = m.pose.pose.orientation
            yaw = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_euler("ZYX")[0]
            recs.append(
                (
                    m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                    m.pose.pose.position.x,
                    m.pose.pose.position.y,
                    yaw,
                )
            )
    recs = np.array(sorted(recs))
    assert len(recs) == 3952
    span = recs[-1, 0] - recs[0, 0]
    assert frames == int(np.floor(span * 10.0 + 1e-9)) + 1  # 10 Hz grid over the odometry's duration
    with DemoFile(out) as f:
        (did,) = f.demo_ids
        a = f.arrays(did)
        assert f.meta(did)["depth_missing"] is True and f.meta(did)["task"] == "explore"
        np.testing.assert_allclose(a["pose"][0], [0, 0, 0], atol=1e-12)
        # frame 1000 lies between two odometry messages: interpolate and move into the first pose's frame by hand
        k = 1000
        t = a["stamp"][k]
        i = np.searchsorted(recs[:, 0], t)
        w = (t - recs[i - 1, 0]) / (recs[i, 0] - recs[i - 1, 0])
        x, y = (1 - w) * recs[i - 1, 1:3] + w * recs[i, 1:3]
        yaw = recs[i - 1, 3] + w * np.angle(np.exp(1j * (recs[i, 3] - recs[i - 1, 3])))
        x0, y0, yaw0 = recs[0, 1:]
        c, s = np.cos(yaw0), np.sin(yaw0)
        expected = [c * (x - x0) + s * (y - y0), -s * (x - x0) + c * (y - y0), np.angle(np.exp(1j * (yaw - yaw0)))]
        np.testing.assert_allclose(a["pose"][k], expected, atol=1e-9)
        assert np.linalg.norm(a["pose"][k, :2]) > 1.0  # the robot has moved by then


def _kinect(realdata):
    folder = realdata / "kinect_rgbd_5frames"
    depth = [cv2.imread(str(folder / "depth" / f"{i}.pgm"), cv2.IMREAD_UNCHANGED) for i in range(1, 6)]
    poses = np.loadtxt(folder / "pose.txt")
    return depth, poses


def _write_bag(path, kind: str, depth, poses, with_depth=True, compressed=False, detections=None):
    """A bag of 5 depth frames + odometry (from pose.txt) + CameraInfo, at 10 Hz from t = 100 s."""
    from rosbags.typesys import Stores, get_typestore

    from viden.data.importers.rosmsg import register_vision_msgs

    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = ts.types
    if ros1:
        from rosbags.rosbag1 import Writer

        writer, ser = Writer(path), ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer, ser = Writer(path, version=9, storage_plugin=plugin), ts.serialize_cdr
        register_vision_msgs(ts)

    def header(t, frame="camera"):
        stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round((t % 1) * 1e9))
        return (
            T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
            if ros1
            else T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)
        )

    k9 = np.array([KINECT.fx, 0, KINECT.cx, 0, KINECT.fy, KINECT.cy, 0, 0, 1], np.float64)
    info_kw = (
        dict(D=np.zeros(5), K=k9, R=np.eye(3).ravel(), P=np.zeros(12))
        if ros1
        else dict(d=np.zeros(5), k=k9, r=np.eye(3).ravel(), p=np.zeros(12))
    )
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    with writer as w:
        depth_type = "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"
        c_depth = w.add_connection("/camera/depth", depth_type, typestore=ts) if with_depth else None
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        c_info = w.add_connection("/camera/info", "sensor_msgs/msg/CameraInfo", typestore=ts)
        c_det = (
            w.add_connection("/detections", "vision_msgs/msg/Detection2DArray", typestore=ts) if detections else None
        )
        for k, (d, p) in enumerate(zip(depth, poses)):
            t = 100.0 + 0.1 * k
            ns = round(t * 1e9) + 3_000_000  # receive time a little after the stamp
            if with_depth and compressed:  # image_transport compressedDepth: 12-byte header + 16-bit PNG
                png = cv2.imencode(".png", d)[1].tobytes()
                data = np.frombuffer(struct.pack("<iff", 0, 0.0, 0.0) + png, np.uint8)
                msg = T["sensor_msgs/msg/CompressedImage"](
                    header=header(t), format="16UC1; compressedDepth png", data=data
                )
                w.write(c_depth, ns, ser(msg, "sensor_msgs/msg/CompressedImage"))
            elif with_depth:
                msg = T["sensor_msgs/msg/Image"](
                    header=header(t),
                    height=480,
                    width=640,
                    encoding="16UC1",
                    is_bigendian=0,
                    step=1280,
                    data=d.astype("<u2").view(np.uint8).ravel(),
                )
                w.write(c_depth, ns, ser(msg, "sensor_msgs/msg/Image"))
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                orientation=Q(x=p[3], y=p[4], z=p[5], w=p[6]),
            )
            twist = T["geometry_msgs/msg/Twist"](linear=V3(x=0.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0))
            odom = T["nav_msgs/msg/Odometry"](
                header=header(t, "odom"),
                child_frame_id="camera",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
            )
            w.write(c_odom, ns, ser(odom, "nav_msgs/msg/Odometry"))
            info = T["sensor_msgs/msg/CameraInfo"](
                header=header(t),
                height=480,
                width=640,
                distortion_model="plumb_bob",
                binning_x=0,
                binning_y=0,
                roi=roi,
                **info_kw,
            )
            w.write(c_info, ns, ser(info, "sensor_msgs/msg/CameraInfo"))
            if c_det is not None:
                u0, v0, u1, v1 = detections
                bbox = T["vision_msgs/msg/BoundingBox2D"](
                    center=T["vision_msgs/msg/Pose2D"](
                        position=T["vision_msgs/msg/Point2D"](x=(u0 + u1) / 2, y=(v0 + v1) / 2), theta=0.0
                    ),
                    size_x=float(u1 - u0),
                    size_y=float(v1 - v0),
                )
                hyp = T["vision_msgs/msg/ObjectHypothesisWithPose"](
                    hypothesis=T["vision_msgs/msg/ObjectHypothesis"](class_id="person", score=0.9),
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                )
                det = T["vision_msgs/msg/Detection2D"](header=header(t), results=[hyp], bbox=bbox, id="0")
                arr = T["vision_msgs/msg/Detection2DArray"](header=header(t), detections=[det])
                w.write(c_det, ns, ser(arr, "vision_msgs/msg/Detection2DArray"))


@pytest.mark.parametrize("kind", ["ros1", "sqlite3", "mcap"])
def test_bag_round_trip_real_depth(realdata, tmp_path, kind):
    depth, poses = _kinect(realdata)
    bag = tmp_path / ("k.bag" if kind == "ros1" else "k_bag")
    box = (250, 150, 400, 350)
    _write_bag(bag, kind, depth, poses, compressed=kind == "sqlite3", detections=box if kind == "mcap" else None)
    topics = TopicMap(
        depth="/camera/depth",
        odom="/odom",
        camera_info="/camera/info",
        detections="/detections" if kind == "mcap" else None,
    )
    out = tmp_path / "k.h5"
    assert import_bag(bag, out, topics) == 5
    with DemoFile(out) as f:
        assert f.camera == KINECT
        (did,) = f.demo_ids
        mm = np.rint(f.depth_frames(did, np.arange(5)) * 1000).astype(np.uint16)
        np.testing.assert_array_equal(mm, np.stack(depth))  # bit-exact millimetres
        a = f.arrays(did)
        np.testing.assert_allclose(a["stamp"], 100.0 + 0.1 * np.arange(5), atol=1e-6)
        yaw = Rotation.from_quat(poses[:, 3:]).as_euler("ZYX")[:, 0]
        expected = se2_relative(np.r_[poses[0, :2], yaw[0]], np.c_[poses[:, :2], yaw])
        np.testing.assert_allclose(a["pose"], expected, atol=1e-9)
        if kind == "mcap":
            from viden.demos.target import target_from_box

            assert a["target_visible"].all() and f.meta(did)["task"] == "target"
            est = target_from_box(np.array(box), depth[2] / 1000.0, KINECT)
            np.testing.assert_allclose(a["target"][2], est.position, rtol=1e-6)
        else:
            assert not a["target_visible"].any() and f.meta(did)["task"] == "explore"


def test_bag_without_depth_topic_names_it(realdata, tmp_path):
    depth, poses = _kinect(realdata)
    bag = tmp_path / "nodepth_bag"
    _write_bag(bag, "sqlite3", depth, poses, with_depth=False)
    with pytest.raises(
        BagImportError,
        match=r"depth topic '/camera/depth' not in the bag; its topics: /camera/info "
        r"\(sensor_msgs/msg/CameraInfo\), /odom \(nav_msgs/msg/Odometry\)",
    ):
        read_bag(bag, TopicMap(depth="/camera/depth", odom="/odom", camera_info="/camera/info"))
    with pytest.raises(BagImportError, match=r"odometry topic '/pose' not in the bag"):
        read_bag(bag, TopicMap(depth="/camera/depth", odom="/pose"))


def test_bag_resize_and_split(realdata, tmp_path):
    depth, poses = _kinect(realdata)
    bag = tmp_path / "k.bag"
    _write_bag(bag, "ros1", depth, poses)
    cam, demos = read_bag(
        bag,
        TopicMap(depth="/camera/depth", odom="/odom", camera_info="/camera/info"),
        resize=(160, 120),
        max_duration_s=0.25,
    )
    assert cam == KINECT.scaled(160, 120)
    assert [len(d) for d in demos] == [3, 2] and [d.demo_id for d in demos] == ["k_000", "k_001"]
    np.testing.assert_allclose(demos[1].pose[0], [0, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(demos[0].depth[0], cv2.resize(depth[0], (160, 120), interpolation=cv2.INTER_NEAREST))
