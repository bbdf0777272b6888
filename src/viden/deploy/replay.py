"""Replay a recorded ROS 1 / ROS 2 bag through a policy runner: a video of the plans, latency JSON, a rerun view.

    python deploy.py replay bag=<bag> checkpoint=<ckpt> | artifact=<folder> [topics.depth=...] [robot=go2]
        [video=mp4|gif|null] [viewer=rerun [viewer.save=<file>.rrd]]

Messages are read in bag order with the importer's decoding (:mod:`viden.data.importers.rosmsg`) and
topic map (:class:`viden.data.importers.rosbag.TopicMap`): each depth frame steps the runner with the
latest odometry and the detection (box or PointStamped target) nearest in time within ``tolerance_s``.
The depth topic's frame rate is measured first (:func:`depth_rate_hz`); a bag slower than the demonstrations
the policy was trained on is refused before any frame is stepped
(``viden.deploy.settings.check_stream_rate``).
Written to ``out``: ``replay.mp4`` (``video=gif``: ``replay.gif``), one frame per depth frame stepped: the depth
with the plan drawn over it beside a bird's-eye view of the body frame (``viden.deploy.draw``); ``replay.json``
(latency percentiles, stop reasons, frame count, the depth topic's rate) and ``trajectories.npz`` (stamps,
trajectories, stops). With a rerun recording (``viewer=rerun``) every frame is logged as well
(``viden.deploy.viewer``): the robot on its odometry, the depth, every plan and candidate, each stop's reason.
"""

from __future__ import annotations

import json
import logging
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from viden.data.importers import rosmsg
from viden.data.importers.rosbag import TopicMap
from viden.deploy.draw import draw_frame, scan_points, topdown_plan
from viden.deploy.export import latency_stats
from viden.deploy.runner import PolicyRunner
from viden.deploy.settings import check_stream_rate, runner_overrides
from viden.deploy.viewer import log_replay_frame
from viden.errors import ConfigError
from viden.runfolder import removes_empty_run_on_failure
from viden.video import VIDEO_FORMATS, side_by_side, write_video
from viden.viewer import log_camera, log_walk, recording

if TYPE_CHECKING:
    import rerun as rr

log = logging.getLogger(__name__)


def _open(bag: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    store = Stores.ROS1_NOETIC if bag.suffix == ".bag" else Stores.ROS2_HUMBLE
    reader = AnyReader([bag], default_typestore=get_typestore(store))
    reader.open()
    rosmsg.register_vision_msgs(reader.typestore)
    return reader


def depth_rate_hz(reader, connections: list, frames: int = 30) -> float | None:
    """Frames per second of a bag's depth topic: 1 / the median period between the stamps of its first ``frames``
    messages (header stamps, else the bag's receive times); None with fewer than two distinct stamps."""
    stamps = []
    for conn, t_ns, raw in reader.messages(connections=connections):
        stamps.append(rosmsg.stamp_s(reader.deserialize(raw, conn.msgtype), t_ns))
        if len(stamps) >= frames:
            break
    periods = np.diff(np.sort(np.asarray(stamps, dtype=np.float64)))
    periods = periods[periods > 0]
    return float(1.0 / np.median(periods)) if len(periods) else None


def replay_bag(
    runner: PolicyRunner,
    bag: str | Path,
    topics: TopicMap,
    out: str | Path,
    camera_height: float = 0.3,
    tolerance_s: float = 0.05,
    label: str | None = "person",
    rgb_size: tuple[int, int] | None = None,
    max_frames: int | None = None,
    video: str | None = "mp4",
    viewer: rr.RecordingStream | None = None,
    camera_pitch: float = 0.0,
    viewer_depth: bool = True,
) -> dict:
    """Runs ``runner`` over the depth frames of ``bag`` and writes the video, statistics and trajectories.

    Args:
        runner: the policy runner (reset first).
        bag: a ROS 1 ``.bag`` file or a ROS 2 bag folder.
        topics: which topics hold depth, odometry, detections / target (``rgb`` and ``camera_info`` unused).
        out: output folder (created).
        camera_height: of the drawing's floor projection (m).
        tolerance_s: largest |detection stamp - depth stamp| for a detection to count.
        label: detection class to follow (None = any).
        rgb_size: (W, H) of the image the detection boxes refer to, when not the depth image.
        max_frames: stop after this many depth frames.
        video: "mp4" or "gif": write ``replay.<video>``, one frame per depth frame (None: statistics and
            trajectories only); with candidate selection also ``candidates.png``, the frame with the most
            rejected candidates.
        viewer: a rerun recording (``viden.viewer.open_recording``) to log every frame into, or None.
        camera_pitch: downward tilt of the camera (rad), for the viewer's camera and the obstacle scan drawn.
        viewer_depth: log the depth frames into ``viewer`` (False: plans, poses and stops only).

    Returns:
        The statistics written to ``replay.json``.
    """
    if video is not None and video not in VIDEO_FORMATS:
        raise ConfigError(f"replay: video={video!r}, expected one of {VIDEO_FORMATS} or null (no video)")
    bag, out = Path(bag), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = runner.settings
    reader = _open(bag)
    try:
        present = {c.topic for c in reader.connections}
        if topics.depth not in present:
            raise ValueError(f"{bag}: depth topic {topics.depth!r} not in the bag; its topics: {sorted(present)}")
        wanted = {t for t in (topics.depth, topics.odom, topics.detections, topics.target) if t in present}
        missing = [t for t in (topics.odom, topics.detections, topics.target) if t and t not in present]
        if missing:
            log.warning("%s: topics %s not in the bag; replaying without them", bag, missing)
        conns = [c for c in reader.connections if c.topic in wanted]
        stream_hz = depth_rate_hz(reader, [c for c in conns if c.topic == topics.depth])
        check_stream_rate(s.rate_hz, stream_hz, f"{bag}: depth topic {topics.depth!r}")
        runner.reset()
        odom, detection = None, None
        frames, lat, reasons, stamps, trajs, stops, poses = [], [], Counter(), [], [], [], []
        best = None  # (rejected candidates, frame index) of the frame written to candidates.png
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = rosmsg.stamp_s(msg, t_ns)
            if conn.topic == topics.odom:
                odom = np.array(rosmsg.odom_xyyaw(msg))
            elif conn.topic == topics.detections:
                dets = [d for d in rosmsg.detections_of(msg) if label is None or d[2] == label]
                detection = (stamp, max(dets, key=lambda d: d[1])[0] if dets else None, None)
            elif conn.topic == topics.target:
                detection = (stamp, None, rosmsg.point_in_body(msg))
            else:
                depth = rosmsg.depth_mm(msg, s.max_depth).astype(np.float32) * np.float32(1e-3)
                box = target = None
                if detection is not None and abs(detection[0] - stamp) <= tolerance_s:
                    _, box, target = detection
                res = runner.step(depth, stamp, target=target, box=box, odom=odom, rgb_size=rgb_size)
                reasons[res.reason.split(":")[0]] += 1
                lat.append(res.latency_ms)
                stamps.append(stamp)
                trajs.append(res.full)
                stops.append(res.stop)
                cam = s.camera.scaled(depth.shape[1], depth.shape[0])
                if video:
                    scale = max(1, round(384 / max(depth.shape)))
                    view = draw_frame(depth, res, cam, camera_height, s.max_depth, scale)
                    above = topdown_plan(res, scan_points(depth, res, cam, camera_height, camera_pitch), view.shape[0])
                    frames.append(side_by_side(view, above))
                    if res.rejected is not None and (best is None or res.rejected.sum() > best[0]):
                        best = (int(res.rejected.sum()), len(frames) - 1)  # the frame selection mattered most
                if viewer is not None:
                    if len(stamps) == 1:  # the camera once, at the depth's resolution
                        log_camera(viewer, "world/robot/camera", cam, camera_height, camera_pitch)
                    poses.append(np.zeros(3) if odom is None else odom)
                    log_replay_frame(
                        viewer,
                        len(stamps) - 1,
                        stamp - stamps[0],
                        poses[-1],
                        depth if viewer_depth else None,
                        res,
                        s.max_depth,
                    )
                if max_frames is not None and len(stamps) >= max_frames:
                    break
    finally:
        reader.close()
    if not stamps:
        raise ValueError(f"{bag}: no messages on the depth topic {topics.depth!r}")
    stats = {
        "bag": str(bag),
        "frames": len(stamps),
        "stream_rate_hz": None if stream_hz is None else round(stream_hz, 3),
        "stops": int(sum(stops)),
        "reasons": dict(reasons),
        "latency": latency_stats(lat),
        "backend": runner.backend.name,
        "precision": getattr(runner.backend, "precision", "fp32"),
    }
    if video:
        stats["video"] = write_video(out / f"replay.{video}", frames, s.rate_hz).name
    if viewer is not None:
        log_walk(viewer, "world/odometry", np.array(poses))
    if best is not None:
        cv2.imwrite(str(out / "candidates.png"), frames[best[1]][..., ::-1])
        stats["candidates_png"] = {"file": "candidates.png", "frame": best[1], "rejected": best[0]}
    np.savez_compressed(
        out / "trajectories.npz", stamp=np.array(stamps), trajectory=np.stack(trajs), stop=np.array(stops)
    )
    (out / "replay.json").write_text(json.dumps(stats, indent=2))
    log.info("replayed %d frames of %s into %s", len(stamps), bag, out)
    return stats


@removes_empty_run_on_failure
def replay(cfg) -> dict:
    """``python deploy.py replay ...``: builds the runner (``checkpoint`` eager or ``artifact``) and replays ``bag``."""
    from hydra.utils import instantiate

    robot = instantiate(cfg.robot)
    overrides = runner_overrides(cfg.get("runner"), keep_defaults=cfg.get("artifact") is None)
    if cfg.get("artifact"):
        spin, cpus = bool(cfg.get("spin", True)), cfg.get("cpus") or None
        precision = str(cfg.get("precision", "fp32"))
        runner = PolicyRunner.from_artifact(
            cfg.artifact, cfg.backend, int(cfg.threads), spin, overrides, cpus, precision=precision
        )
    elif cfg.get("checkpoint"):
        import torch

        torch.set_num_threads(int(cfg.threads))
        runner = PolicyRunner.from_checkpoint(cfg.checkpoint, robot=robot, settings=overrides)
    else:
        raise ConfigError("replay: give checkpoint=<ckpt> or artifact=<folder>")
    t = cfg.topics
    topics = TopicMap(depth=t.depth, odom=t.get("odom"), detections=t.get("detections"), target=t.get("target"))
    height = cfg.get("camera_height") or robot.camera_height
    rgb_size = tuple(cfg.rgb_size) if cfg.get("rgb_size") else None
    out = Path(cfg.get("out") or cfg.paths.output_dir)
    view = cfg.get("viewer")  # conf/viewer, when chosen
    with recording("viden-replay", view is not None, view.get("save") if view else None) as rec:
        stats = replay_bag(
            runner, cfg.bag, topics, out, height, cfg.tolerance_s, cfg.get("label"), rgb_size, cfg.get("max_frames"),
            cfg.get("video") or None, rec, robot.camera_pitch, bool(view.get("depth", True)) if view else True,
        )  # fmt: skip
    print(json.dumps(stats, indent=2))  # CLI output for people
    return stats
