"""The runner's output in the rerun viewer, one camera frame at a time: what replay and the closed-loop evaluation log.

Below a body entity ``<body>`` (``viden.viewer``'s conventions: its transform is the robot's pose, its camera a
child) every frame gets

- ``<body>/camera/depth``: the depth frame (shown in 2-D and back-projected in 3-D);
- ``<body>/plan/executed`` and ``<body>/plan/full``: the executed waypoints and the whole trajectory, on the floor;
- ``<body>/plan/candidates``: with candidate selection, every candidate's executed part, refused ones black,
  kept ones grey and the chosen one magenta (``RunnerOutput.candidates`` / ``rejected`` / ``chosen``);
- ``<body>/target`` and ``<body>/goal``: the target the runner used and its intermediate goal (unless hidden);
- ``<body>/obstacles``: the obstacle points selection and the monitor checked (when they ran);

and ``<status>`` a text line on every stop, ``stop: <reason>`` at warning level. What a frame does not have
(no plan on a stop, no target when none was seen) is cleared, so the viewer never shows a stale plan.

A replay (:func:`log_replay_frame`) puts the body ``world/robot`` on the bag's odometry (the odometry's origin is
the world), its stops in ``status/stops`` and the step's latency in ``status/latency_ms``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from viden.deploy.runner import RunnerOutput
from viden.viewer import depth_image, on_floor, pose_transform, set_frame

if TYPE_CHECKING:
    import rerun as rr

EXECUTED, FULL, KEPT, REFUSED, TARGET, GOAL, POINTS = (
    (220, 0, 220),
    (240, 140, 240),
    (150, 150, 150),
    (0, 0, 0),
    (220, 40, 40),
    (250, 160, 0),
    (90, 90, 90),
)


def _path(waypoints: np.ndarray) -> np.ndarray:
    """(k + 1, 3) a body-frame trajectory from the body's origin, on the floor."""
    return on_floor(np.concatenate([np.zeros((1, 2)), np.asarray(waypoints, np.float64)[:, :2]]))


def log_plan(rec: rr.RecordingStream, body: str, out: RunnerOutput) -> None:
    """Logs the plan, candidates, target, goal and obstacle points of one runner output below ``body``."""
    import rerun as rr

    def put(entity: str, archetype) -> None:
        rec.log(f"{body}/{entity}", archetype if archetype is not None else rr.Clear(recursive=False))

    plan = not out.stop
    put("plan/executed", rr.LineStrips3D([_path(out.waypoints)], colors=[EXECUTED], radii=[0.03]) if plan else None)
    put("plan/full", rr.LineStrips3D([_path(out.full)], colors=[FULL], radii=[0.012]) if plan else None)
    candidates = None
    if out.candidates is not None:
        n = len(out.waypoints)
        colours = [
            EXECUTED if i == out.chosen else (REFUSED if out.rejected[i] else KEPT) for i in range(len(out.candidates))
        ]
        candidates = rr.LineStrips3D([_path(c[:n]) for c in out.candidates], colors=colours, radii=[0.01])
    put("plan/candidates", candidates)
    target = None if out.target is None else rr.Points3D(on_floor(out.target), colors=[TARGET], radii=[0.12])
    put("target", target)
    put("goal", rr.Points3D(on_floor(out.goal), colors=[GOAL], radii=[0.08]) if out.goal_mask < 0.5 else None)
    points = None if out.points is None or not len(out.points) else out.points
    put("obstacles", None if points is None else rr.Points3D(on_floor(points, 0.05), colors=[POINTS], radii=[0.03]))


def log_runner_frame(
    rec: rr.RecordingStream, body: str, status: str, depth_m: np.ndarray | None, out: RunnerOutput, max_depth: float
) -> None:
    """One camera frame: the depth (metres, or uint16 millimetres; None: none) under ``body``'s camera,
    :func:`log_plan`, and a line in ``status`` on a stop."""
    import rerun as rr

    if depth_m is not None:
        rec.log(f"{body}/camera/depth", depth_image(depth_m, max_depth))
    log_plan(rec, body, out)
    if out.stop:
        rec.log(status, rr.TextLog(f"stop: {out.reason}", level=rr.TextLogLevel.WARN))


def log_replay_frame(
    rec: rr.RecordingStream,
    index: int,
    seconds: float,
    odom: np.ndarray,
    depth_m: np.ndarray | None,
    out: RunnerOutput,
    max_depth: float,
) -> None:
    """Frame ``index`` of a replay, ``seconds`` after its first: the robot at ``odom`` (3,), its depth, plan and
    stop (:func:`log_runner_frame`) and latency. The camera is logged once beforehand (``viden.viewer.log_camera``
    at ``world/robot/camera``)."""
    import rerun as rr

    set_frame(rec, index, seconds)
    rec.log("world/robot", pose_transform(odom))
    rec.log("status/latency_ms", rr.Scalars(float(out.latency_ms)))
    log_runner_frame(rec, "world/robot", "status/stops", depth_m, out, max_depth)
