"""The sample recording in ``data/samples/``.

    python -m viden.deploy.sample write [data/samples/zedm_walk] [--force]     # regenerate the sample

**The sample** is a few seconds of a synthesized demonstration written as a ROS 2 bag (mcap storage,
zstd-compressed chunks) with the topics, types and encodings a ZED Mini wrapper and a person detector
publish, so that every tool that reads real recordings (``deploy.py replay``, ``viden import-bag``,
``ros2 bag play``) can be tried on it. It is demo 0 of the synthesizer's seed 0
(:func:`viden.demos.synth.make_demo` with the default settings: an outdoor scene, the realisable operator
walking to the human with a hand-held camera), frames :data:`FIRST` to ``FIRST + FRAMES - 1``: 4 s at
10 Hz, the stream rate the runner expects (``RunnerSettings.rate_hz``), at the policy's resolution
(96 x 96, the ZED Mini's field of view; the runner resizes any other size itself). Per frame, in this order
of receive time, a few milliseconds after its header stamp:

- ``odom`` (nav_msgs/Odometry): the demo's drifting odometry of the camera;
- ``detections`` (vision_msgs/Detection2DArray, Humble+ layout): the simulator's person detector's box in the
  depth image's pixels, class ``person``, score :data:`SCORE` (the simulated detector has no score); an
  empty array where the detector sees nobody or the box cannot be located in the depth. Detections come
  before the depth so that replay, which reads in bag order, pairs each frame with its own detection;
- ``camera_info`` (sensor_msgs/CameraInfo): ``Intrinsics.zed_mini(96, 96)``;
- ``depth`` (sensor_msgs/Image ``16UC1``, millimetres, 0 = no measurement).

Header stamps are :data:`START_NS` plus the demo's stamps (within 0.2 us: the header conversion goes through
float64 seconds); receive times are exact. The bag's ``custom_data`` (``metadata.yaml``) names where it comes
from and the camera's mean height above the floor. Every draw comes from the seeds,
so the same code and libraries write the same messages (a test writes the bag again and compares every
message with the committed one); the mcap file's header names the rosbags version that wrote it.
"""

from __future__ import annotations

import argparse
import logging
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from viden.camera import Intrinsics
from viden.data.importers.rosbag import TopicMap

log = logging.getLogger(__name__)

SAMPLE = Path("data/samples/zedm_walk")  # repository-relative, as the Makefile runs it
SEED, DEMO, FIRST, FRAMES = 0, 0, 10, 40  # demo DEMO of the synthesizer's seed SEED, frames FIRST..FIRST+FRAMES-1
RATE_HZ = 10.0
IMAGE_SIZE = (96, 96)  # (H, W)
START_NS = 1_700_000_000_000_000_000  # header stamp of the demo's t = 0 (2023-11-14, a plausible robot clock)
SCORE = 0.9
TOPICS = TopicMap(
    depth="/zedm/zed_node/depth/depth_registered",
    odom="/zedm/zed_node/odom",
    camera_info="/zedm/zed_node/depth/camera_info",
    detections="/detections",
)
FRAME_IDS = {"odom": "odom", "camera": "zedm_camera_link", "optical": "zedm_left_camera_optical_frame"}
RECEIVE_MS = {"odom": 2, "detections": 4, "camera_info": 5, "depth": 6}  # receive time after the header stamp
CAMERA_HEIGHT_KEY = "viden.camera_height_m"
SOURCE_KEY = "viden.source"


@dataclass(frozen=True)
class SampleFrames:
    """The sample's frames before they become messages.

    Attributes:
        depth_mm: (FRAMES, H, W) uint16 millimetres.
        pose: (FRAMES, 3) odometry (x, y, yaw), m and rad.
        bbox: (FRAMES, 4) float32 detection boxes in depth pixels, NaN = nobody detected.
        stamp_ns: (FRAMES,) int64 header stamps.
        camera_height: mean camera height above the floor over the frames (m).
        source: where the frames come from.
    """

    depth_mm: np.ndarray
    pose: np.ndarray
    bbox: np.ndarray
    stamp_ns: np.ndarray
    camera_height: float
    source: str


def sample_frames() -> SampleFrames:
    """Synthesizes the sample's frames (5-15 s on one core: the whole 12 s demo is walked and rendered)."""
    from viden.demofile.file import depth_to_mm
    from viden.demos.synth import SYNTH_VERSION, SynthSettings, make_demo

    settings = SynthSettings(camera=Intrinsics.zed_mini(IMAGE_SIZE[1], IMAGE_SIZE[0]), rate_hz=RATE_HZ)
    demo, truth = make_demo(SEED, DEMO, "target", settings)
    if len(demo.stamp) < FIRST + FRAMES:
        raise RuntimeError(
            f"sample: demo {DEMO} of seed {SEED} has {len(demo.stamp)} frames, fewer than {FIRST + FRAMES}"
        )
    sl = slice(FIRST, FIRST + FRAMES)
    return SampleFrames(
        depth_mm=depth_to_mm(demo.depth[sl], settings.camera.max_depth),
        pose=demo.pose[sl],
        bbox=demo.bbox[sl],
        stamp_ns=START_NS + np.round(demo.stamp[sl] * 1e9).astype(np.int64),
        camera_height=round(float(np.mean(truth.walk.height[sl])), 3),
        source=(
            f"viden.deploy.sample: frames {FIRST}-{FIRST + FRAMES - 1} of demo {DEMO} of seed {SEED} "
            f"(viden synth v{SYNTH_VERSION}, {demo.attrs['scene']})"
        ),
    )


def write_sample(path: str | Path, frames: SampleFrames | None = None, force: bool = False) -> Path:
    """Writes the sample bag folder ``path`` (``<name>.mcap`` + ``metadata.yaml``), atomically.

    Args:
        path: the bag folder to write.
        frames: the frames (default :func:`sample_frames`).
        force: replace an existing ``path`` (else it is refused).

    Returns:
        ``path``.
    """
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from viden.data.importers.rosmsg import register_vision_msgs
    from viden.deploy import messages

    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists; pass --force to replace it")
    frames = sample_frames() if frames is None else frames
    ts = get_typestore(Stores.ROS2_HUMBLE)
    register_vision_msgs(ts)
    types = ts.types.__getitem__
    camera = Intrinsics.zed_mini(IMAGE_SIZE[1], IMAGE_SIZE[0])
    kinds = {
        "odom": (TOPICS.odom, "nav_msgs/msg/Odometry"),
        "detections": (TOPICS.detections, "vision_msgs/msg/Detection2DArray"),
        "camera_info": (TOPICS.camera_info, "sensor_msgs/msg/CameraInfo"),
        "depth": (TOPICS.depth, "sensor_msgs/msg/Image"),
    }
    staging = path.with_name(f".{path.name}.tmp")  # rosbags names the storage file after its folder: same name
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    tmp = staging / path.name
    try:
        writer = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.set_custom_data(SOURCE_KEY, frames.source)
        writer.set_custom_data(CAMERA_HEIGHT_KEY, f"{frames.camera_height:.3f}")
        with writer:
            conns = {k: writer.add_connection(topic, msgtype, typestore=ts) for k, (topic, msgtype) in kinds.items()}
            for i, t_ns in enumerate(int(t) for t in frames.stamp_ns):
                t = t_ns * 1e-9
                box = frames.bbox[i]
                built = {
                    "odom": messages.pose_to_odometry(frames.pose[i], t, FRAME_IDS["odom"], FRAME_IDS["camera"], types),
                    "detections": messages.boxes_to_detections(
                        [] if np.isnan(box).any() else [(box, SCORE, "person")], t, FRAME_IDS["optical"], types
                    ),
                    "camera_info": messages.intrinsics_to_camera_info(camera, t, FRAME_IDS["optical"], types),
                    "depth": messages.depth_to_image(frames.depth_mm[i], t, FRAME_IDS["optical"], types),
                }
                for kind, msg in built.items():
                    data = ts.serialize_cdr(msg, kinds[kind][1])
                    writer.write(conns[kind], t_ns + RECEIVE_MS[kind] * 1_000_000, data)
        if path.exists():
            shutil.rmtree(path)
        tmp.rename(path)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    log.info("wrote the sample bag %s (%d frames)", path, len(frames.stamp_ns))
    return path


def custom_data(bag: str | Path) -> dict[str, str]:
    """The ``custom_data`` of a ROS 2 bag folder's ``metadata.yaml`` ({} when it has none)."""
    import yaml

    info = yaml.safe_load((Path(bag) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return dict(info.get("custom_data") or {})


def main(argv: list[str] | None = None) -> int:
    """``python -m viden.deploy.sample write``: see the module's docstring."""
    parser = argparse.ArgumentParser(prog="python -m viden.deploy.sample", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    w = sub.add_parser("write", help="synthesize the sample bag again (deterministic)")
    w.add_argument("path", type=Path, nargs="?", default=SAMPLE, help=f"bag folder (default {SAMPLE})")
    w.add_argument("--force", action="store_true", help="replace an existing bag")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    path = write_sample(args.path, force=args.force)
    size = sum(f.stat().st_size for f in path.iterdir())
    print(f"{path}: {FRAMES} frames at {RATE_HZ:g} Hz, {size / 1024:.0f} KiB")  # CLI output for people
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
