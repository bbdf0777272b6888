"""The committed sample bag (``data/samples/``) holds what ``viden.deploy.sample`` documents and is written again
identically."""

from __future__ import annotations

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
