"""One demo in the rerun viewer, frame by frame, with what training cuts from it (``viden show ... --rerun``).

For every frame t the window of :mod:`viden.data.windows` is cut as the dataset cuts it (its label trajectory,
intermediate goal and memory; the goal time t* drawn from a seeded generator), so what the viewer shows is
what a policy is trained on. ``viden.viewer``'s conventions, the world being the demo's start pose:

- ``world/walk`` and ``world/detections``: the whole path and every detection's target carried into the world
  (static; a standing person is a tight cluster, its spread the detector's noise and the odometry's drift);
- ``world/body``: the pose at t; below it ``camera`` (at ``camera_height``) with ``camera/depth`` and the
  detection's ``camera/box``, ``target`` (s_t when seen), ``future`` (the window's labels: poses t+1 .. t+h,
  real steps only), ``goal`` (the intermediate goal unless masked), ``memory`` (the memory's target, its age as
  the label) and ``context`` (the poses of the context frames);
- ``memory/depth``: the memory's depth frame; ``status/target_visible``, ``status/goal_masked`` and
  ``status/memory_age_s`` (while there is a memory) as time series.

What a frame lacks (no detection, a masked goal, no memory) is cleared rather than left from an earlier frame.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from viden.camera import Intrinsics
from viden.data.track import DemoTrack
from viden.data.windows import WindowConfig, make_window
from viden.demofile.demo import Demo
from viden.geometry import se2_relative
from viden.viewer import depth_image, log_camera, log_walk, on_floor, pose_transform, set_frame

if TYPE_CHECKING:
    import rerun as rr

HANDHELD_HEIGHT = 0.4  # m: the middle of the hand-held camera's 0.3-0.5 m (conf/robot/handheld.yaml)
TARGET, GOAL, FUTURE, MEMORY, CONTEXT = (220, 40, 40), (250, 160, 0), (220, 0, 220), (40, 160, 220), (120, 120, 120)


def log_demo(
    rec: rr.RecordingStream,
    demo: Demo,
    camera: Intrinsics,
    window: WindowConfig | None = None,
    seed: int = 0,
    camera_height: float = HANDHELD_HEIGHT,
) -> int:
    """Logs every frame of ``demo`` (module docstring).

    Args:
        rec: the recording (``viden.viewer.open_recording``).
        demo: the demo, with its depth frames.
        camera: the demo file's camera (the depth's intrinsics).
        window: how windows are cut (default: ``WindowConfig()``, the defaults of ``conf/data/h5.yaml``).
        seed: of the goal times t*.
        camera_height: metres above the floor, to place the camera (a demo file does not record it).

    Returns:
        The number of frames logged.
    """
    import rerun as rr

    window = window or WindowConfig()
    rng = np.random.default_rng(seed)
    pose = np.asarray(demo.pose, np.float64)
    track = DemoTrack(pose, demo.target, demo.target_visible, demo.stamp, demo.task)
    log_walk(rec, "world/walk", pose)
    if track.seen.any():
        seen = on_floor(track.target_world[track.seen], 0.05)
        rec.log("world/detections", rr.Points3D(seen, colors=[(*TARGET, 90)], radii=[0.03]), static=True)
    log_camera(rec, "world/body/camera", camera, camera_height)

    def put(entity: str, archetype) -> None:
        rec.log(entity, archetype if archetype is not None else rr.Clear(recursive=False))

    for t in range(len(demo)):
        w = make_window(track, t, window, rng)
        set_frame(rec, t, demo.stamp[t] - demo.stamp[0])
        rec.log("world/body", pose_transform(pose[t]))
        rec.log("world/body/camera/depth", depth_image(demo.depth[t], camera.max_depth))
        box = None if demo.bbox is None else demo.bbox[t]
        boxed = box is not None and np.isfinite(box).all()
        put("world/body/camera/box", rr.Boxes2D(array=box, array_format=rr.Box2DFormat.XYXY) if boxed else None)
        seen = bool(track.seen[t])
        put("world/body/target", rr.Points3D(on_floor(track.target[t]), colors=[TARGET], radii=[0.1]) if seen else None)
        real = w.waypoints[w.waypoints_mask > 0]
        future = on_floor(np.concatenate([np.zeros((1, 2)), real[:, :2]]))
        put("world/body/future", rr.LineStrips3D([future], colors=[FUTURE], radii=[0.02]) if len(real) else None)
        masked = bool(w.goal_mask > 0.5)
        put("world/body/goal", None if masked else rr.Points3D(on_floor(w.goal), colors=[GOAL], radii=[0.08]))
        remembered = bool(w.memory_valid > 0.5)
        memory = rr.Points3D(on_floor(w.memory_target), colors=[MEMORY], radii=[0.08], labels=[f"{w.memory_age:.1f} s"])
        put("world/body/memory", memory if remembered else None)
        put("memory/depth", depth_image(demo.depth[w.memory_idx], camera.max_depth) if remembered else None)
        context = on_floor(se2_relative(pose[t], pose[w.context_idx]))
        rec.log("world/body/context", rr.Points3D(context, colors=[CONTEXT], radii=[0.03]))
        rec.log("status/target_visible", rr.Scalars(float(seen)))
        rec.log("status/goal_masked", rr.Scalars(float(masked)))
        put("status/memory_age_s", rr.Scalars(float(w.memory_age)) if remembered else None)
    return len(demo)
