"""The sample recording in ``data/samples/`` and ``make replay``, which replays it through an exported runner.

    python -m viden.deploy.sample write [data/samples/zedm_walk] [--force]     # regenerate the sample
    python -m viden.deploy.sample replay [--checkpoint CKPT] [--out DIR]        # make replay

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
from and the camera's mean height above the floor (``replay`` draws with it). Every draw comes from the seeds,
so the same code and libraries write the same messages (a test writes the bag again and compares every
message with the committed one); the mcap file's header names the rosbags version that wrote it.

**make replay** (:func:`replay_sample`) replays the sample through the ONNX runner of a checkpoint (the one
``make demo`` trains, when it exists), or, on a clean clone, of an untrained paper-size ViDEN (random
weights, seed 0, the deploy benchmark's normaliser): its trajectories mean nothing, but the pipeline, the
video and the latency are those of the paper-size runner. The export is kept in ``<out>/artifact`` and
reused while the checkpoint file is unchanged.
"""

from __future__ import annotations

import argparse
import json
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
REPLAY_OUT = Path("outputs/replay")
DEMO_CHECKPOINT = Path("outputs/demo/train/checkpoints/last.ckpt")  # what `make demo` trains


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


def replay_policy(checkpoint: str | Path | None):
    """The policy ``make replay`` exports: the checkpoint's where it exists, else an untrained paper-size ViDEN.

    Returns:
        (policy, run config, what): the ``nn.Module``, the run config (``{}`` for the untrained one) and a line
        saying which policy it is, for the output.
    """
    import torch

    from viden.models.io import load_policy

    if checkpoint is not None and Path(checkpoint).is_file():
        policy, config = load_policy(checkpoint)
        return policy, config, f"checkpoint {checkpoint}"
    from viden.data.normalize import Normalizer
    from viden.models.viden import ViDEN, VidenConfig

    torch.manual_seed(0)
    normalizer = Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15)  # benchmarks/bench_deploy
    policy = ViDEN(VidenConfig(), normalizer).eval()
    missing = "no checkpoint given" if checkpoint is None else f"no checkpoint at {checkpoint} (make demo trains one)"
    what = f"untrained paper-size ViDEN (random weights, seed 0; {missing}): its trajectories mean nothing"
    return policy, {}, what


def replay_source(checkpoint: str | Path | None, robot) -> dict:
    """What :func:`export_for_replay`'s export depends on: the checkpoint file (path and sha256; None for the
    untrained fallback), the robot's spec and viden's version."""
    from dataclasses import asdict

    from viden import __version__
    from viden.deploy.artifact import sha256

    exists = checkpoint is not None and Path(checkpoint).is_file()
    return {
        "checkpoint": str(checkpoint) if exists else None,
        "checkpoint_sha256": sha256(checkpoint) if exists else None,
        "robot": asdict(robot),
        "version": __version__,
    }


def export_for_replay(checkpoint: str | Path | None, robot, folder: str | Path) -> tuple[Path, str]:
    """The ONNX artifact of :func:`replay_policy` in ``folder``: reused when its ``source.json`` holds the same
    :func:`replay_source`, else exported again.

    Returns:
        (the artifact folder, the line saying which policy it holds).
    """
    from viden.deploy.artifact import read_manifest
    from viden.deploy.export import export_artifact
    from viden.deploy.settings import settings_from_config

    folder = Path(folder)
    source = replay_source(checkpoint, robot)
    record = folder / "source.json"
    if record.is_file():
        kept = json.loads(record.read_text())
        if {k: kept.get(k) for k in source} == source:
            try:
                read_manifest(folder)
            except (OSError, ValueError) as e:
                log.warning("%s: exported runner unusable (%s); exporting again", folder, e)
            else:
                log.info("%s: reusing the exported runner of the same policy", folder)
                return folder, kept["what"]
    shutil.rmtree(folder, ignore_errors=True)
    policy, config, what = replay_policy(checkpoint)
    settings = settings_from_config(config, policy.config, robot)
    log.info("exporting %s to ONNX into %s (minutes on 2 cores; kept for the next replay)", what.split(":")[0], folder)
    # without onnxscript's optimiser, which doubles the export time for 10 % faster planner steps (docs/deploy.md)
    export_artifact(policy, settings, folder, formats=("onnx",), optimize=False, trained_on=config.get("trained_on"))
    record.write_text(json.dumps({**source, "what": what}, indent=1))
    return folder, what


def replay_sample(
    out: str | Path = REPLAY_OUT,
    checkpoint: str | Path | None = DEMO_CHECKPOINT,
    bag: str | Path = SAMPLE,
    robot: str = "go2",
    threads: int = 2,
    video: str | None = "mp4",
) -> dict:
    """``make replay``: replays ``bag`` (the sample) through the ONNX runner of ``checkpoint`` on ``robot``.

    Args:
        out: output folder: the video, ``replay.json``, ``trajectories.npz`` and ``artifact/``.
        checkpoint: the checkpoint to export; a missing file (a clean clone) or None falls back to an untrained
            paper-size ViDEN, which the output says.
        bag: a bag with the sample's topics (:data:`TOPICS`).
        robot: ``conf/robot/<robot>.yaml``.
        threads: ONNX Runtime threads.
        video: "mp4" or "gif" (``replay.<video>``), or None for no video.

    Returns:
        The statistics of ``replay.json`` (``viden.deploy.replay.replay_bag``) plus ``policy``: which policy ran.
    """
    from viden.deploy.replay import replay_bag
    from viden.deploy.runner import PolicyRunner
    from viden.sim.robots import get_robot

    out = Path(out)
    spec = get_robot(robot)
    artifact, what = export_for_replay(checkpoint, spec, out / "artifact")
    runner = PolicyRunner.from_artifact(artifact, "onnx", threads)
    height = float(custom_data(bag).get(CAMERA_HEIGHT_KEY, spec.camera_height))
    stats = replay_bag(runner, bag, TOPICS, out, camera_height=height, video=video)
    stats["policy"] = what
    (out / "replay.json").write_text(json.dumps(stats, indent=2))
    return stats


def main(argv: list[str] | None = None) -> int:
    """``python -m viden.deploy.sample write|replay``: see the module's docstring."""
    parser = argparse.ArgumentParser(prog="python -m viden.deploy.sample", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    w = sub.add_parser("write", help="synthesize the sample bag again (deterministic)")
    w.add_argument("path", type=Path, nargs="?", default=SAMPLE, help=f"bag folder (default {SAMPLE})")
    w.add_argument("--force", action="store_true", help="replace an existing bag")
    r = sub.add_parser("replay", help="replay the sample through an exported runner (make replay)")
    r.add_argument("--checkpoint", type=Path, default=DEMO_CHECKPOINT, help=f"default {DEMO_CHECKPOINT}")
    r.add_argument("--bag", type=Path, default=SAMPLE, help=f"default {SAMPLE}")
    r.add_argument("--out", type=Path, default=REPLAY_OUT, help=f"default {REPLAY_OUT}")
    r.add_argument("--robot", default="go2", help="conf/robot/<robot>.yaml (default go2)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.command == "write":
        path = write_sample(args.path, force=args.force)
        size = sum(f.stat().st_size for f in path.iterdir())
        print(f"{path}: {FRAMES} frames at {RATE_HZ:g} Hz, {size / 1024:.0f} KiB")  # CLI output for people
        return 0
    stats = replay_sample(args.out, args.checkpoint, args.bag, args.robot)
    lat = stats["latency"]
    print(f"policy: {stats['policy']}")  # CLI output for people
    print(
        f"replayed {stats['frames']} frames of {args.bag} ({stats['stream_rate_hz']} Hz): stops {stats['stops']}, "
        f"reasons {stats['reasons']}, latency p50 {lat['p50_ms']:.1f} ms, p95 {lat['p95_ms']:.1f} ms"
    )
    print(f"wrote {args.out / stats['video']}, {args.out / 'replay.json'}, {args.out / 'trajectories.npz'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
