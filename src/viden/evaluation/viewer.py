"""Closed-loop trials in the rerun viewer (``eval.py ... viewer=rerun [viewer.save=<file>.rrd]``).

Trials run in worker processes, the recording lives in the parent: each trial gathers a :class:`TrialTrace` (per
camera frame its time, depth, detection box and the runner's whole output, candidates included) that travels
back with its result, and the parent logs it with :func:`log_trial` as results come in, then drops it. The
world itself needs no tracing: a scene's world at time t is ``World(scene)`` stepped to t.

One recording holds every trial, each below its own prefix ``<model>/<level>/<scene>/run_<k>`` (the model as
``m<i>``; the tab carries its row label) with ``viden.viewer``'s conventions:

- ``<trial>/world/obstacles``: the scene's boxes, walls and the fence as boxes, cylinders as cylinders, in 3-D
  at their heights (static; every frame when the scene has moving obstacles);
- ``<trial>/world/human``: the person (a cylinder) and the goal radius around it, every frame (it may walk);
- ``<trial>/world/robot``: the robot's true pose every frame, its footprint and camera (static), below it
  what ``viden.deploy.viewer`` logs (depth, plans, candidates, target, goal) and the detector's box in the image;
- ``<trial>/world/path``: the whole driven path (static);
- ``<trial>/status``: every stop's reason and, at the last frame, the outcome.

:func:`send_layout` adds a blueprint with one tab per trial: the 3-D world, the camera image and the status log.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from viden.camera import Intrinsics
from viden.deploy.runner import RunnerOutput
from viden.deploy.viewer import log_runner_frame
from viden.sim.robots import RobotSpec
from viden.sim.scene import Scene
from viden.sim.world import World
from viden.viewer import log_camera, log_walk, on_floor, pose_transform, set_frame, yaw_quaternions

if TYPE_CHECKING:
    import rerun as rr

OBSTACLE, FENCE, MOVING, HUMAN, ROBOT = (110, 110, 110), (140, 80, 40), (240, 150, 40), (220, 40, 40), (40, 90, 220)


@dataclass
class TrialTrace:
    """What one trial shows in the viewer, per camera frame (n frames).

    Attributes:
        camera: the depth camera (its resolution is the depth's); max_depth: metres, of the depth's colours.
        time: (n,) simulated seconds of each frame.
        box: (n, 4) the detector's box in depth pixels, NaN where the person was not detected.
        outputs: the runner's output of each frame.
        depth: (n, H, W) uint16 millimetres of each frame, or None when not kept.
    """

    camera: Intrinsics
    max_depth: float
    time: np.ndarray
    box: np.ndarray
    outputs: list[RunnerOutput]
    depth: np.ndarray | None = None


@dataclass
class TraceRecorder:
    """Gathers a :class:`TrialTrace` frame by frame, of a runner with this ``camera`` and ``max_depth``;
    ``depth=False`` keeps no depth frames (a smaller recording)."""

    camera: Intrinsics
    max_depth: float
    depth: bool = True
    _time: list[float] = field(default_factory=list)
    _box: list[np.ndarray] = field(default_factory=list)
    _outputs: list[RunnerOutput] = field(default_factory=list)
    _depth: list[np.ndarray] = field(default_factory=list)

    def add(self, time: float, depth_m: np.ndarray, box: np.ndarray | None, out: RunnerOutput) -> None:
        """One frame: its time (s), its (H, W) depth in metres, the detection box (or None) and the runner's output."""
        self._time.append(float(time))
        self._box.append(np.full(4, np.nan, np.float32) if box is None else np.asarray(box, np.float32))
        self._outputs.append(out)
        if self.depth:
            self._depth.append(np.round(np.clip(depth_m, 0.0, 65.535) * 1000.0).astype(np.uint16))

    def finish(self) -> TrialTrace:
        """The trace of the frames added so far."""
        return TrialTrace(
            self.camera,
            self.max_depth,
            np.array(self._time),
            np.array(self._box, np.float32).reshape(-1, 4),
            list(self._outputs),
            np.stack(self._depth) if self.depth and self._depth else None,
        )


def trial_prefix(model: int, level: str, scene: str, run: int) -> str:
    """The entity prefix of one trial: ``m<model>/<level>/<scene>/run_<run>``, each part escaped for rerun."""
    import rerun as rr

    return "/".join(rr.escape_entity_path_part(str(p)) for p in (f"m{model}", level, scene, f"run_{run}"))


def _log_obstacles(rec: rr.RecordingStream, entity: str, world: World, static: bool) -> None:
    import rerun as rr

    b = world.boxes
    if len(b):
        fence = np.arange(len(b)) >= len(b) - world.n_fence
        colours = np.where(fence[:, None], FENCE, OBSTACLE)
        rec.log(
            f"{entity}/boxes",
            rr.Boxes3D(
                centers=np.stack([b[:, 0], b[:, 1], b[:, 6] / 2], -1),
                half_sizes=np.stack([b[:, 2], b[:, 3], b[:, 6] / 2], -1),
                quaternions=yaw_quaternions(np.arctan2(b[:, 5], b[:, 4])),
                colors=colours,
                fill_mode=rr.components.FillMode.Solid,
            ),
            static=static,
        )
    c = world.circles[:-1]  # the last circle is the human
    if len(c):
        rec.log(
            f"{entity}/cylinders",
            rr.Cylinders3D(
                lengths=c[:, 3], radii=c[:, 2], centers=np.stack([c[:, 0], c[:, 1], c[:, 3] / 2], -1),
                colors=[OBSTACLE], fill_mode=rr.components.FillMode.Solid,
            ),
            static=static,
        )  # fmt: skip


def _ring(radius: float, n: int = 48) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    return on_floor(np.stack([radius * np.cos(a), radius * np.sin(a)], -1), 0.01)


def log_trial(
    rec: rr.RecordingStream,
    prefix: str,
    scene: Scene,
    robot: RobotSpec,
    trajectory: np.ndarray,
    trace: TrialTrace,
    outcome: str,
    end_time: float,
) -> None:
    """Logs one trial below ``prefix`` (module docstring).

    Args:
        rec: the recording.
        prefix: :func:`trial_prefix` of the trial.
        scene: its scene; robot: the robot driven.
        trajectory: (n + 1, 3) the robot's world poses: at each frame, then at the end.
        trace: what the trial gathered.
        outcome: the last status line, e.g. "success after 12.3 s".
        end_time: simulated seconds at the end (the last pose of ``trajectory``, the outcome's line).
    """
    import rerun as rr

    world, body = World(scene), f"{prefix}/world/robot"
    moving = bool(scene.moving_obstacles)
    _log_obstacles(rec, f"{prefix}/world/obstacles", world, static=True)
    tg = scene.target
    human = rr.Cylinders3D(lengths=[tg.height], radii=[tg.radius], centers=[[0, 0, tg.height / 2]], colors=[HUMAN])
    rec.log(f"{prefix}/world/human/body", human, static=True)
    rec.log(
        f"{prefix}/world/human/goal_radius", rr.LineStrips3D([_ring(scene.goal_radius)], colors=[HUMAN]), static=True
    )
    footprint = rr.Cylinders3D(lengths=[0.3], radii=[robot.radius], centers=[[0, 0, 0.15]], colors=[ROBOT])
    rec.log(f"{body}/footprint", footprint, static=True)
    log_camera(rec, f"{body}/camera", trace.camera, robot.camera_height, robot.camera_pitch)
    log_walk(rec, f"{prefix}/world/path", trajectory)
    status = f"{prefix}/status"
    for i, (t, out) in enumerate(zip(trace.time, trace.outputs)):
        set_frame(rec, i, t)
        world.step(t)
        if moving:
            _log_obstacles(rec, f"{prefix}/world/obstacles", world, static=False)
        rec.log(f"{prefix}/world/human", rr.Transform3D(translation=[*world.target_xy, 0.0]))
        rec.log(body, pose_transform(trajectory[i]))
        log_runner_frame(rec, body, status, None if trace.depth is None else trace.depth[i], out, trace.max_depth)
        box = trace.box[i]
        seen = np.isfinite(box).all()
        rec.log(
            f"{body}/camera/box",
            rr.Boxes2D(array=box, array_format=rr.Box2DFormat.XYXY, colors=[HUMAN])
            if seen
            else rr.Clear(recursive=False),
        )
    set_frame(rec, len(trace.outputs), end_time)
    rec.log(body, pose_transform(trajectory[-1]))
    rec.log(status, rr.TextLog(outcome, level=rr.TextLogLevel.INFO))


def log_result(rec: rr.RecordingStream, result, scene: Scene, robot: RobotSpec) -> None:
    """:func:`log_trial` of a ``viden.evaluation.closed_loop.TrialResult`` that carries its trace, with its outcome
    as the last line, e.g. "collision with fence after 5.2 s (3 stops of 52 frames)"."""
    r = result
    what = f"collision with {r.collided_with}" if r.outcome == "collision" else r.outcome
    outcome = f"{what} after {r.time:g} s ({r.stops} stops of {r.frames} frames)"
    prefix = trial_prefix(r.model, r.level, r.scene, r.run)
    log_trial(rec, prefix, scene, robot, r.trajectory, r.trace, outcome, r.time)


def send_layout(rec: rr.RecordingStream, trials: list[tuple[int, str, str, int]], labels: list[str]) -> None:
    """A blueprint with one tab per trial ((model, level, scene, run), in this order; ``labels``: the models' row
    labels): the 3-D world beside the camera image and the status log."""
    import rerun.blueprint as rrb

    tabs = []
    for m, level, scene, run in trials:
        p = trial_prefix(m, level, scene, run)
        camera = rrb.Spatial2DView(origin=f"/{p}/world/robot/camera", name="camera")
        status = rrb.TextLogView(origin=f"/{p}/status", name="status")
        world = rrb.Spatial3DView(origin=f"/{p}/world", name="world")
        tabs.append(
            rrb.Horizontal(
                world, rrb.Vertical(camera, status), column_shares=[2, 1], name=f"{labels[m]}: {scene} run {run}"
            )
        )
    rec.send_blueprint(rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=False))
