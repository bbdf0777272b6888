"""Bag replay (a ROS 2 bag written here) and the ``deploy.py`` / ``deploy.py replay`` entry functions."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from viden.data.importers.rosbag import TopicMap
from viden.deploy.replay import draw_frame, project_waypoints, replay_bag
from viden.deploy.runner import PolicyRunner, RunnerOutput

N_FRAMES = 12


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """12 depth frames (16UC1, 40x48, a wall approaching) at 10 Hz, odometry at 20 Hz, a target every 2nd frame."""
    from rosbags.rosbag2 import Writer

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    path = tmp_path_factory.mktemp("bags") / "walk"

    def header(t):
        return T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round((t % 1) * 1e9)), frame_id="camera"
        )

    with Writer(path, version=9) as w:
        c_depth = w.add_connection("/depth", "sensor_msgs/msg/Image", typestore=ts)
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        c_tgt = w.add_connection("/target", "geometry_msgs/msg/PointStamped", typestore=ts)
        V3, Q, P = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Point"]
        for k in range(2 * N_FRAMES):
            t = 50.0 + 0.05 * k
            pose = T["geometry_msgs/msg/Pose"](position=P(x=0.04 * k, y=0.0, z=0.0), orientation=Q(x=0, y=0, z=0, w=1))
            twist = T["geometry_msgs/msg/Twist"](linear=V3(x=0, y=0, z=0), angular=V3(x=0, y=0, z=0))
            odom = T["nav_msgs/msg/Odometry"](
                header=header(t), child_frame_id="base",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
            )  # fmt: skip
            w.write(c_odom, round(t * 1e9), ts.serialize_cdr(odom, "nav_msgs/msg/Odometry"))
            if k % 2:
                continue
            mm = np.full((40, 48), 6000 - 200 * k, np.uint16)
            mm[:4] = 0
            img = T["sensor_msgs/msg/Image"](
                header=header(t), height=40, width=48, encoding="16UC1", is_bigendian=0, step=96,
                data=np.frombuffer(mm.tobytes(), np.uint8).copy(),
            )  # fmt: skip
            w.write(c_depth, round(t * 1e9) + 1000, ts.serialize_cdr(img, "sensor_msgs/msg/Image"))
            if k % 4 == 0:
                pt = T["geometry_msgs/msg/PointStamped"](header=header(t), point=P(x=4.0, y=0.5, z=0.0))
                w.write(c_tgt, round(t * 1e9), ts.serialize_cdr(pt, "geometry_msgs/msg/PointStamped"))
    return path


TOPICS = TopicMap(depth="/depth", odom="/odom", target="/target")


def test_replay_writes_video_statistics_and_trajectories(artifact, bag, tmp_path):
    import imageio.v3 as iio

    runner = PolicyRunner.from_artifact(artifact, "onnx", settings={"timeout_ms": 1e6})
    stats = replay_bag(runner, bag, TOPICS, tmp_path, camera_height=0.3)
    assert stats["frames"] == N_FRAMES and stats["stops"] == 0 and stats["reasons"] == {"ok": N_FRAMES}
    assert set(stats["latency"]) == {"p50_ms", "p95_ms", "p99_ms", "mean_ms"}
    assert json.loads((tmp_path / "replay.json").read_text())["frames"] == N_FRAMES
    video = iio.imread(tmp_path / stats["video"])
    assert video.shape[0] == N_FRAMES and video.shape[-1] == 3
    npz = np.load(tmp_path / "trajectories.npz")
    assert npz["trajectory"].shape == (N_FRAMES, 32, 3)
    np.testing.assert_allclose(np.diff(npz["stamp"]), 0.1, atol=1e-6)


def test_replay_with_candidates_draws_them_into_candidates_png(tiny_ckpt, go2, bag, tmp_path):
    import imageio.v3 as iio

    # a margin no plan can keep to the approaching wall: every candidate is rejected, every frame a stop
    settings = {"timeout_ms": 1e6, "candidates": 3, "selection": {"margin": 9.0}}
    runner = PolicyRunner.from_checkpoint(tiny_ckpt, robot=go2, settings=settings)
    stats = replay_bag(runner, bag, TOPICS, tmp_path, camera_height=0.3)
    assert stats["reasons"] == {"selection": N_FRAMES}
    assert stats["candidates_png"] == {"file": "candidates.png", "frame": 0, "rejected": 3}
    img = iio.imread(tmp_path / "candidates.png")
    assert img.shape == iio.imread(tmp_path / stats["video"])[0].shape
    lower = img[img.shape[0] // 2 :]  # the floor, where plans are drawn; the bag's only invalid pixels are on top
    assert (lower.max(axis=-1) < 60).any()  # the rejected candidates are drawn in black (anti-aliased)


def test_replay_measures_the_bags_rate_and_refuses_one_slower_than_the_training_demos(go2, bag, tmp_path):
    from tests.deploy.conftest import model_cfg, tiny_policy
    from viden.models.io import save_policy

    stats = {}
    for rate in (10.0, 20.0):  # the bag's depth comes at 10 Hz
        config = {"data": {"context": 2}, "trained_on": {"rate_hz": rate}}
        ckpt = save_policy(tmp_path / f"trained_{rate:g}hz.ckpt", tiny_policy(), model_cfg(), config)
        runner = PolicyRunner.from_checkpoint(ckpt, robot=go2, settings={"timeout_ms": 1e6})
        assert runner.settings.rate_hz == rate
        if rate == 10.0:
            stats = replay_bag(runner, bag, TOPICS, tmp_path / "ok", video=False)
            continue
        with pytest.raises(ValueError) as e:
            replay_bag(runner, bag, TOPICS, tmp_path / "refused", video=False)
        assert "depth topic '/depth'" in str(e.value)
        assert "the stream gives 10 Hz frames, but the policy was trained on 20 Hz demonstrations" in str(e.value)
        assert not (tmp_path / "refused" / "replay.json").exists()  # refused before any frame
    assert stats["frames"] == N_FRAMES and stats["stream_rate_hz"] == pytest.approx(10.0)


def test_replay_refuses_a_missing_depth_topic(artifact, bag, tmp_path):
    runner = PolicyRunner.from_artifact(artifact, "onnx")
    with pytest.raises(ValueError, match="depth topic '/nope' not in the bag"):
        replay_bag(runner, bag, TopicMap(depth="/nope"), tmp_path)


def test_waypoints_project_onto_the_floor():
    from viden.camera import Intrinsics

    cam = Intrinsics.zed_mini(96, 96)
    uv = project_waypoints(np.array([[2.0, 0.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), cam, 0.3)
    np.testing.assert_allclose(uv[0], [48.0, 48.0 + cam.fy * 0.3 / 2.0])  # straight ahead, below the centre
    assert uv[1, 0] < 48.0 and np.isnan(uv[2]).all()  # left of centre; behind the camera: not drawn
    out = RunnerOutput(np.zeros((16, 3), np.float32), np.zeros((32, 3), np.float32), True, "stale frame", 1.0)
    img = draw_frame(np.full((24, 24), 3.0, np.float32), out, cam.scaled(24, 24), 0.3, 10.0, scale=2)
    assert img.shape == (48, 48, 3) and img.dtype == np.uint8


def test_deploy_and_replay_entry_points(tiny_ckpt, bag, tmp_path):
    from tests.deploy.conftest import compose
    from viden.deploy.export import deploy
    from viden.deploy.replay import replay

    art = tmp_path / "art"
    cfg = compose("deploy", [f"checkpoint={tiny_ckpt}", "robot=turtlebot3", f"out={art}", "formats=[onnx]"], tmp_path)
    deploy(cfg)
    assert (art / "runner.yaml").is_file() and not (art / "planner.pt").exists()
    overrides = [f"bag={bag}", f"artifact={art}", "topics.depth=/depth", "topics.odom=/odom", "topics.target=/target",
                 f"out={tmp_path / 'replay'}", "video=false", "+runner.timeout_ms=1e6"]  # fmt: skip
    stats = replay(compose("replay", overrides, tmp_path))
    assert stats["frames"] == N_FRAMES and "video" not in stats


@pytest.mark.realdata
def test_replay_of_a_real_bag_without_depth_says_what_it_has(realdata, artifact, tmp_path):
    """The real Husky ROS 1 bag has odometry but no depth: the replay names the bag's topics."""
    runner = PolicyRunner.from_artifact(artifact, "onnx")
    bag = realdata / "husky_odometry_bag" / "test1.bag"
    topics = TopicMap(depth="/camera/depth", odom="/husky_velocity_controller/odom")
    with pytest.raises(ValueError, match=r"depth topic '/camera/depth' not in the bag; its topics: .*/imu/data"):
        replay_bag(runner, bag, topics, tmp_path)
