"""The committed sample bag (``data/samples/``) holds what ``viden.deploy.sample`` documents, is written again
identically, and ``make replay`` (``replay_sample``) replays it through an exported runner."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from viden.deploy import sample

REPO = Path(__file__).resolve().parents[2]
BAG = REPO / sample.SAMPLE
TYPES = {
    sample.TOPICS.depth: "sensor_msgs/msg/Image",
    sample.TOPICS.odom: "nav_msgs/msg/Odometry",
    sample.TOPICS.camera_info: "sensor_msgs/msg/CameraInfo",
    sample.TOPICS.detections: "vision_msgs/msg/Detection2DArray",
}


def _open(bag: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from viden.data.importers.rosmsg import register_vision_msgs

    reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    reader.open()
    register_vision_msgs(reader.typestore)
    return reader


def _raw_messages(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, receive time in ns, serialised message) of every message, in bag order."""
    reader = _open(bag)
    try:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    finally:
        reader.close()


def test_the_committed_sample_holds_what_the_module_documents():
    from viden.camera import Intrinsics
    from viden.data.importers.rosbag import read_bag
    from viden.deploy.replay import depth_rate_hz

    files = sorted(p.name for p in BAG.iterdir())
    assert files == ["metadata.yaml", f"{BAG.name}.mcap"]
    assert sum(p.stat().st_size for p in BAG.iterdir()) < 1 << 20  # small enough to commit: under 1 MiB
    reader = _open(BAG)
    try:
        assert {c.topic: c.msgtype for c in reader.connections} == TYPES
        assert {c.topic: c.msgcount for c in reader.connections} == dict.fromkeys(TYPES, sample.FRAMES)
        depth_conns = [c for c in reader.connections if c.topic == sample.TOPICS.depth]
        assert depth_rate_hz(reader, depth_conns) == pytest.approx(sample.RATE_HZ, rel=1e-4)
        assert reader.duration == pytest.approx((sample.FRAMES - 1) * 1e9 / sample.RATE_HZ + 4e6)  # odom .. depth
    finally:
        reader.close()
    data = sample.custom_data(BAG)
    assert data[sample.SOURCE_KEY].startswith(f"viden.deploy.sample: frames {sample.FIRST}-{sample.FIRST + 39} of")
    assert 0.3 <= float(data[sample.CAMERA_HEIGHT_KEY]) <= 0.5  # the hand-held camera's range
    # the importer reads it as one demo of FRAMES frames at RATE_HZ, with the camera and the detections
    topics = sample.TOPICS
    camera, (demo,) = read_bag(BAG, topics, rate_hz=sample.RATE_HZ, target_label="person")
    assert camera == Intrinsics.zed_mini(96, 96)
    assert len(demo.stamp) == sample.FRAMES and demo.depth.shape == (sample.FRAMES, 96, 96)
    np.testing.assert_allclose(np.diff(demo.stamp), 1.0 / sample.RATE_HZ, atol=1e-6)
    assert demo.stamp[0] == pytest.approx(sample.START_NS * 1e-9 + sample.FIRST / sample.RATE_HZ)
    assert demo.task == "target" and 30 <= demo.target_visible.sum() < sample.FRAMES  # a few frames without one
    assert (demo.depth > 0).mean() > 0.5 and demo.depth.max() <= 10000


def test_the_sample_is_synthesized_again_identically(tmp_path):
    """``python -m viden.deploy.sample write`` reproduces the committed bag's messages and receive times (5-15 s:
    a whole demo is synthesized), and writes through a staging folder that it removes."""
    assert sample.main(["write", str(tmp_path / BAG.name)]) == 0
    assert _raw_messages(tmp_path / BAG.name) == _raw_messages(BAG)
    assert sample.custom_data(tmp_path / BAG.name) == sample.custom_data(BAG)
    assert sorted(p.name for p in tmp_path.iterdir()) == [BAG.name]
    with pytest.raises(FileExistsError, match="exists; pass --force to replace it"):
        sample.write_sample(tmp_path / BAG.name)


def test_without_a_checkpoint_replay_runs_an_untrained_paper_size_viden(tmp_path):
    from viden.models.viden import ViDEN, VidenConfig

    policy, config, what = sample.replay_policy(tmp_path / "last.ckpt")
    assert isinstance(policy, ViDEN) and policy.config == VidenConfig() and config == {}
    assert what.startswith("untrained paper-size ViDEN") and f"no checkpoint at {tmp_path / 'last.ckpt'}" in what


def test_make_replay_writes_the_video_and_statistics_of_every_frame(tiny_ckpt, artifact, tmp_path):
    """``make replay``'s code path on the tiny checkpoint, whose export the deploy tests share: it is found in
    ``<out>/artifact`` with its ``source.json``, as a second ``make replay`` finds its own."""
    import shutil

    import imageio.v3 as iio

    from viden.sim.robots import get_robot

    shutil.copytree(artifact, tmp_path / "artifact")
    source = {**sample.replay_source(tiny_ckpt, get_robot("go2")), "what": f"checkpoint {tiny_ckpt}"}
    (tmp_path / "artifact" / "source.json").write_text(json.dumps(source))
    stats = sample.replay_sample(tmp_path, tiny_ckpt, BAG)
    assert stats["frames"] == sample.FRAMES and stats["stream_rate_hz"] == pytest.approx(sample.RATE_HZ)
    assert stats["policy"] == f"checkpoint {tiny_ckpt}" and stats["backend"] == "onnx"
    assert sum(stats["reasons"].values()) == sample.FRAMES
    assert json.loads((tmp_path / "replay.json").read_text()) == stats
    video = iio.imread(tmp_path / stats["video"])
    assert stats["video"] == "replay.mp4" and len(video) == sample.FRAMES  # one frame per depth frame
    assert np.load(tmp_path / "trajectories.npz")["trajectory"].shape == (sample.FRAMES, 32, 3)
    assert (tmp_path / "artifact" / "encoder.onnx").read_bytes() == (artifact / "encoder.onnx").read_bytes()


@pytest.mark.slow
def test_make_replay_exports_the_checkpoint_once(tiny_ckpt, tmp_path):
    """The export itself (about 30 s on 2 cores for the tiny checkpoint), and its reuse by the next replay."""
    stats = sample.replay_sample(tmp_path, tiny_ckpt, BAG, video=None)
    assert stats["frames"] == sample.FRAMES and stats["policy"] == f"checkpoint {tiny_ckpt}"
    source = json.loads((tmp_path / "artifact" / "source.json").read_text())
    assert source["checkpoint"] == str(tiny_ckpt) and source["robot"]["name"] == "go2"
    exported = (tmp_path / "artifact" / "encoder.onnx").stat().st_mtime_ns
    assert sample.replay_sample(tmp_path, tiny_ckpt, BAG, video=None)["frames"] == sample.FRAMES
    assert (tmp_path / "artifact" / "encoder.onnx").stat().st_mtime_ns == exported  # not exported again
