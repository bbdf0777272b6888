"""Bag replay (a ROS 2 bag written here): its MP4 / GIF, its rerun recording, and the ``deploy.py`` /
``deploy.py replay`` entry functions."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from viden.data.importers.rosbag import TopicMap
from viden.deploy.draw import draw_frame, project_waypoints, topdown_plan
from viden.deploy.replay import replay_bag
from viden.deploy.runner import PolicyRunner, RunnerOutput
from viden.video import count_frames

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


def test_replay_writes_an_mp4_of_every_frame_statistics_and_trajectories(artifact, bag, tmp_path):
    import imageio_ffmpeg

    runner = PolicyRunner.from_artifact(artifact, "onnx", settings={"timeout_ms": 1e6})
    stats = replay_bag(runner, bag, TOPICS, tmp_path, camera_height=0.3)
    assert stats["frames"] == N_FRAMES and stats["stops"] == 0 and stats["reasons"] == {"ok": N_FRAMES}
    assert set(stats["latency"]) == {"p50_ms", "p95_ms", "p99_ms", "mean_ms"}
    assert json.loads((tmp_path / "replay.json").read_text())["frames"] == N_FRAMES
    assert stats["video"] == "replay.mp4" and count_frames(tmp_path / "replay.mp4") == N_FRAMES
    frames = imageio_ffmpeg.read_frames(str(tmp_path / "replay.mp4"))
    # the 48x40 depth enlarged 8 times (384 x 320) beside a 320 x 320 view from above, padded to 16-pixel blocks
    assert next(frames)["size"] == (384 + 4 + 320 + 12, 320)
    frames.close()
    npz = np.load(tmp_path / "trajectories.npz")
    assert npz["trajectory"].shape == (N_FRAMES, 32, 3)
    np.testing.assert_allclose(np.diff(npz["stamp"]), 0.1, atol=1e-6)


def test_replay_with_candidates_draws_them_into_candidates_png(tiny_ckpt, go2, bag, tmp_path):
    import imageio.v3 as iio

    # a margin no plan can keep to the approaching wall: every candidate is rejected, every frame a stop
    settings = {"timeout_ms": 1e6, "candidates": 3, "selection": {"margin": 9.0}}
    runner = PolicyRunner.from_checkpoint(tiny_ckpt, robot=go2, settings=settings)
    stats = replay_bag(runner, bag, TOPICS, tmp_path, camera_height=0.3, video="gif")
    assert stats["reasons"] == {"selection": N_FRAMES} and count_frames(tmp_path / "replay.gif") == N_FRAMES
    assert stats["candidates_png"] == {"file": "candidates.png", "frame": 0, "rejected": 3}
    img = iio.imread(tmp_path / "candidates.png")
    assert img.shape == iio.imread(tmp_path / stats["video"], index=0).shape
    depth_view = img[img.shape[0] // 2 :, :384]  # the floor, where plans are drawn; the bag's invalid pixels are on top
    assert (depth_view.max(axis=-1) < 60).any()  # the rejected candidates are drawn in black (anti-aliased)


def test_replay_logs_every_frame_into_a_rerun_recording(tiny_ckpt, go2, bag, tmp_path):
    from viden.viewer import frame_counts, recording

    settings = {"timeout_ms": 1e6, "candidates": 3, "selection": {"margin": 9.0}}  # every frame a selection stop
    runner = PolicyRunner.from_checkpoint(tiny_ckpt, robot=go2, settings=settings)
    with recording("viden-replay", True, tmp_path / "replay.rrd") as rec:
        replay_bag(runner, bag, TOPICS, tmp_path, camera_height=0.3, video=None, viewer=rec)
    counts = frame_counts(tmp_path / "replay.rrd")
    for entity in ("/world/robot", "/world/robot/camera/depth", "/world/robot/plan/candidates", "/status/stops",
                   "/status/latency_ms", "/world/robot/plan/executed", "/world/robot/obstacles"):  # fmt: skip
        assert counts[entity] == N_FRAMES, entity  # (the plan cleared on every stop is a row too)
    assert counts["/world/robot/camera"] == 0 and counts["/world/odometry"] == 0  # static: the camera, the path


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
            stats = replay_bag(runner, bag, TOPICS, tmp_path / "ok", video=None)
            continue
        with pytest.raises(ValueError) as e:
            replay_bag(runner, bag, TOPICS, tmp_path / "refused", video=None)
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


def test_the_view_from_above_puts_the_plan_ahead_of_the_robot():
    full = np.stack([np.linspace(0.1, 3.0, 32), np.zeros(32), np.zeros(32)], -1).astype(np.float32)
    out = RunnerOutput(full[:16], full, False, "ok", 1.0, target=np.array([4.0, 0.0], np.float32))
    img = topdown_plan(out, np.array([[2.0, 1.5]]), size=120, ahead=6.0)  # 20 pixels a metre
    r, g, b = np.moveaxis(img.astype(int), -1, 0)
    magenta = np.argwhere((r > 150) & (b > 150) & (g < 120))  # anti-aliased: the thin line is not pure magenta
    assert len(magenta) and (magenta[:, 1].min() >= 58) and (magenta[:, 1].max() <= 61)  # straight up the middle
    assert magenta[:, 0].min() == pytest.approx(108 - 3.0 * 20, abs=2)  # 3 m ahead of the robot at row 108
    assert tuple(img[108 - 40, 60 - 30]) == (70, 70, 70)  # the obstacle point 2 m ahead, 1.5 m to the left


@pytest.mark.slow
def test_deploy_and_replay_entry_points(tiny_ckpt, bag, tmp_path):
    from tests.deploy.conftest import compose
    from viden.deploy.export import deploy
    from viden.deploy.replay import replay
    from viden.viewer import frame_counts

    art = tmp_path / "art"
    cfg = compose("deploy", [f"checkpoint={tiny_ckpt}", "robot=turtlebot3", f"out={art}", "formats=[onnx]"], tmp_path)
    deploy(cfg)
    assert (art / "runner.yaml").is_file() and not (art / "planner.pt").exists()
    overrides = [f"bag={bag}", f"artifact={art}", "topics.depth=/depth", "topics.odom=/odom", "topics.target=/target",
                 f"out={tmp_path / 'replay'}", "video=null", "+runner.timeout_ms=1e6", "viewer=rerun",
                 f"viewer.save={tmp_path / 'replay.rrd'}", "viewer.depth=false"]  # fmt: skip
    stats = replay(compose("replay", overrides, tmp_path))
    assert stats["frames"] == N_FRAMES and "video" not in stats
    counts = frame_counts(tmp_path / "replay.rrd")
    assert counts["/world/robot/plan/executed"] == N_FRAMES and "/world/robot/camera/depth" not in counts


@pytest.mark.realdata
def test_replay_of_a_real_bag_without_depth_says_what_it_has(realdata, artifact, tmp_path):
    """The real Husky ROS 1 bag has odometry but no depth: the replay names the bag's topics."""
    runner = PolicyRunner.from_artifact(artifact, "onnx")
    bag = realdata / "husky_odometry_bag" / "test1.bag"
    topics = TopicMap(depth="/camera/depth", odom="/husky_velocity_controller/odom")
    with pytest.raises(ValueError, match=r"depth topic '/camera/depth' not in the bag; its topics: .*/imu/data"):
        replay_bag(runner, bag, topics, tmp_path)


@pytest.mark.parametrize("with_odometry", [True, False])
def test_replay_feeds_the_bags_odometry_into_viden_ms_obstacle_memory(bag, tmp_path, with_odometry):
    """The bag's wall is 6.0 - 0.2 k m ahead at depth frame k (k = 0, 2, ..., 22) while the odometry has moved
    0.04 k m: at the last frame (x = 0.88 m) the wall of frame k lies 7.12 - 0.16 k - 2.0 m ahead, and the raster
    (rows of 0.25 m from 2 m behind, 4 m ahead) holds one row per frame within reach. Without odometry only
    the current frame's wall is there."""
    import torch

    from viden.camera import Intrinsics
    from viden.data.normalize import Normalizer
    from viden.deploy.settings import RunnerSettings
    from viden.models.viden import ViDEN, VidenConfig
    from viden.scanmemory import MemorySpec, RasterGrid

    spec = MemorySpec(memory_s=2.0, grid=RasterGrid(ahead=4.0, behind=2.0, side=3.0, cell=0.25))
    torch.manual_seed(0)
    config = VidenConfig(context=2, image_size=(32, 32), token_dim=32, cnn_channels=(8, 16, 16, 32), target_dim=16,
                         n_layers=2, n_heads=2, unet_channels=(16, 32), step_embed_dim=16, memory_inputs=spec,
                         raster_channels=(8, 8, 16, 16))  # fmt: skip
    policy = ViDEN(config, Normalizer(torch.tensor([0.0, 0.0]), torch.tensor([0.1, 0.1]), 0.1)).eval()
    settings = RunnerSettings(context=2, image_size=(32, 32), camera=Intrinsics.zed_mini(32, 32), camera_height=0.4,
                              memory_inputs=spec, timeout_ms=1e9)  # fmt: skip
    runner = PolicyRunner.from_policy(policy, settings, warmup=False)
    rasters: list[np.ndarray] = []
    plan = runner.backend.plan
    runner.backend.plan = lambda inputs: (rasters.append(inputs["scan_raster"][0, 0]), plan(inputs))[1]
    topics = TOPICS if with_odometry else TopicMap(depth="/depth", target="/target")
    stats = replay_bag(runner, bag, topics, tmp_path, camera_height=0.4, video=None)
    assert stats["frames"] == N_FRAMES == len(rasters) and stats["stops"] == 0
    rows = set(np.flatnonzero(rasters[-1].any(axis=1)).tolist())
    ahead = [7.12 - 0.16 * k for k in range(0, 2 * N_FRAMES, 2)]  # + 2 m behind: metres from the raster's edge
    expected = {int(x // 0.25) for x in ahead if x < 6.0} if with_odometry else {int(3.6 // 0.25)}
    assert rows == expected
