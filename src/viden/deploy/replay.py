"""Replay a recorded ROS 1 / ROS 2 bag through a policy runner: trajectories drawn over depth, latency JSON.

    python deploy.py replay bag=<bag> checkpoint=<ckpt> | artifact=<folder> [topics.depth=...] [robot=go2]

Messages are read in bag order with the importer's decoding (:mod:`viden.data.importers.rosmsg`) and
topic map (:class:`viden.data.importers.rosbag.TopicMap`): each depth frame steps the runner with the
latest odometry and the detection (box or PointStamped target) nearest in time within ``tolerance_s``.
The depth topic's frame rate is measured first (:func:`depth_rate_hz`); a bag slower than the demonstrations
the policy was trained on is refused before any frame is stepped
(``viden.deploy.settings.check_stream_rate``).
Written to ``out``: ``replay.mp4`` when imageio has an ffmpeg plugin, else ``replay.gif``; ``replay.json``
(latency percentiles, stop reasons, frame count, the depth topic's rate) and ``trajectories.npz`` (stamps,
trajectories, stops).
"""

from __future__ import annotations

import itertools
import json
import logging
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from viden.camera import Intrinsics
from viden.data.importers import rosmsg
from viden.data.importers.rosbag import TopicMap
from viden.deploy.export import latency_stats
from viden.deploy.runner import PolicyRunner, RunnerOutput
from viden.deploy.settings import check_stream_rate, runner_overrides

log = logging.getLogger(__name__)


def colorize_depth(depth_m: np.ndarray, max_depth: float) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 RGB (turbo colour map, near = red; invalid pixels black)."""
    v = np.clip(depth_m / max_depth, 0.0, 1.0)
    img = cv2.applyColorMap((255 * (1.0 - v)).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    img = np.ascontiguousarray(img)
    img[depth_m <= 0] = 0
    return img


def project_waypoints(waypoints: np.ndarray, camera: Intrinsics, camera_height: float) -> np.ndarray:
    """(k, 2) pixels of body-frame waypoints on the floor (``camera_height`` below the camera); NaN behind it."""
    wp = np.asarray(waypoints, dtype=np.float64)
    pts = np.stack([wp[:, 0], wp[:, 1], np.full(len(wp), -camera_height)], -1)
    uv = camera.body_to_pixel(np.where(pts[:, :1] > 0.05, pts, np.nan))
    return uv


def draw_frame(
    depth_m: np.ndarray, out: RunnerOutput, camera: Intrinsics, camera_height: float, max_depth: float, scale: int = 4
) -> np.ndarray:
    """The colourised depth frame with the executed (solid) and full (thin) trajectories and the status line;
    with candidate selection also every other candidate's executed part (rejected black, kept magenta).

    Args:
        depth_m: (H, W) metres of the frame.
        out: the runner's output for it.
        camera: intrinsics at the depth's resolution.
        camera_height: metres above the floor.
        max_depth: of the colour map.
        scale: the image is enlarged this many times (nearest) before drawing.

    Returns:
        (scale H, scale W, 3) uint8 RGB.
    """
    img = colorize_depth(depth_m, max_depth)
    img = np.ascontiguousarray(cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST))

    def polyline(wps: np.ndarray, colour: tuple[int, int, int], width: int) -> None:
        uv = project_waypoints(np.concatenate([np.zeros((1, 3)), wps]), camera, camera_height) * scale
        pts = [tuple(int(c) for c in p) for p in uv if np.isfinite(p).all() and np.abs(p).max() < 1e5]
        for a, b in itertools.pairwise(pts):
            cv2.line(img, a, b, colour, width, cv2.LINE_AA)

    if out.candidates is not None:  # candidate selection: rejected black, kept magenta, the chosen one white
        n = len(out.waypoints)
        for i, cand in enumerate(out.candidates):
            if i != out.chosen:
                polyline(cand[:n], (0, 0, 0) if out.rejected[i] else (255, 0, 255), 1)
    if not out.stop:
        for wps, width in ((out.full, 1), (out.waypoints, 2)):
            polyline(wps, (255, 255, 255), width)
        if out.target is not None:
            uv = project_waypoints(np.array([[*out.target, 0.0]]), camera, camera_height)[0] * scale
            if np.isfinite(uv).all() and np.abs(uv).max() < 1e5:
                cv2.drawMarker(img, tuple(int(c) for c in uv), (255, 0, 255), cv2.MARKER_CROSS, 12, 2)
    text = f"STOP: {out.reason}" if out.stop else f"{out.latency_ms:.1f} ms"
    cv2.putText(img, text[:48], (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def _open(bag: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    store = Stores.ROS1_NOETIC if bag.suffix == ".bag" else Stores.ROS2_HUMBLE
    reader = AnyReader([bag], default_typestore=get_typestore(store))
    reader.open()
    rosmsg.register_vision_msgs(reader.typestore)
    return reader


def _write_video(frames: list[np.ndarray], out: Path, fps: float) -> Path:
    """MP4 through imageio's pyav or ffmpeg plugin where installed, else a GIF (pillow)."""
    import importlib.util

    import imageio.v3 as iio

    if importlib.util.find_spec("av") is not None:
        path = out / "replay.mp4"
        iio.imwrite(path, np.stack(frames), plugin="pyav", fps=fps, codec="libx264")
    elif importlib.util.find_spec("imageio_ffmpeg") is not None:
        path = out / "replay.mp4"
        iio.imwrite(path, np.stack(frames), plugin="FFMPEG", fps=fps)
    else:
        log.info("no pyav / imageio-ffmpeg: writing a GIF")
        path = out / "replay.gif"
        iio.imwrite(path, np.stack(frames), plugin="pillow", duration=1000.0 / fps, loop=0)
    return path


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
    video: bool = True,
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
        video: write the video (False: statistics and trajectories only); with candidate selection also
            ``candidates.png``, the frame with the most rejected candidates.

    Returns:
        The statistics written to ``replay.json``.
    """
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
        frames, lat, reasons, stamps, trajs, stops = [], [], Counter(), [], [], []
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
                if video:
                    cam = s.camera.scaled(depth.shape[1], depth.shape[0])
                    scale = max(1, round(384 / max(depth.shape)))
                    frames.append(draw_frame(depth, res, cam, camera_height, s.max_depth, scale))
                    if res.rejected is not None and (best is None or res.rejected.sum() > best[0]):
                        best = (int(res.rejected.sum()), len(frames) - 1)  # the frame selection mattered most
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
        stats["video"] = _write_video(frames, out, s.rate_hz).name
    if best is not None:
        cv2.imwrite(str(out / "candidates.png"), frames[best[1]][..., ::-1])
        stats["candidates_png"] = {"file": "candidates.png", "frame": best[1], "rejected": best[0]}
    np.savez_compressed(
        out / "trajectories.npz", stamp=np.array(stamps), trajectory=np.stack(trajs), stop=np.array(stops)
    )
    (out / "replay.json").write_text(json.dumps(stats, indent=2))
    log.info("replayed %d frames of %s into %s", len(stamps), bag, out)
    return stats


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
        raise ValueError("replay: give checkpoint=<ckpt> or artifact=<folder>")
    t = cfg.topics
    topics = TopicMap(depth=t.depth, odom=t.get("odom"), detections=t.get("detections"), target=t.get("target"))
    height = cfg.get("camera_height") or robot.camera_height
    rgb_size = tuple(cfg.rgb_size) if cfg.get("rgb_size") else None
    out = Path(cfg.get("out") or cfg.paths.output_dir)
    stats = replay_bag(
        runner, cfg.bag, topics, out, height, cfg.tolerance_s, cfg.get("label"), rgb_size, cfg.get("max_frames"),
        bool(cfg.video),
    )  # fmt: skip
    print(json.dumps(stats, indent=2))  # CLI output for people
    return stats
