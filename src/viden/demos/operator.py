"""The realisable operator: a person walking the camera by what the camera shows (the default demonstrator).

The operator's decisions follow from what its own camera sees and saw, not from the map: every frame it
looks (``sense``: the depth frame and the detector's target, exactly what is recorded), and the map-free
controller (:mod:`viden.demos.reactive`) decides the next step. So a student that sees the same frames can
imitate the reasons of the walk. Like a person carrying the camera it

- walks at a per-demo cruise speed (``WalkerParams.cruise_range``) with bounded acceleration, turns at most
  ``max_yaw_rate``, keeps a Go2-sized berth (``radius + margin``), and holds the camera 0.3-0.5 m above the
  floor with a slow height variation and smooth hand jitter in yaw (``WalkerParams``);
- towards the human (task-centric): starts (most often facing the human, as a robot starts its trials),
  goes round what is in the way, searches when the human is hidden, ends ``stop_distance`` from it, facing it;
- without a human (task-agnostic, kappa): searches, walking on around obstacles and looking around, for a
  duration from ``WalkerParams.duration_range``;
- sometimes drifts off (``drift_rate`` per second: a yaw-rate bias for a moment, DART-style) and then corrects:
  the recorded future of a state off the operator's own way is the correction.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from viden.camera import Intrinsics
from viden.demos.demonstrator import Demonstrator, Walk, WalkerParams
from viden.demos.reactive import SEARCHES, ReactiveController, ReactiveParams
from viden.demos.student import Student
from viden.demos.walking import SmoothNoise
from viden.geometry import se2_compose, wrap_angle
from viden.sim.world import World

Sense = Callable[[np.ndarray, float, float], tuple[np.ndarray, np.ndarray | None, np.ndarray | None]]
"""``sense(camera pose (3,), camera height, time) -> (depth (H, W) m, target (2,) or None, box (4,) or None)``."""


@dataclass(frozen=True)
class OperatorParams:
    """How the realisable operator walks, besides :class:`WalkerParams` (m, s, rad).

    Attributes:
        radius, margin: the berth kept from obstacles (a Go2's footprint and a margin).
        max_yaw_rate: turning rate limit (rad/s).
        accel: acceleration limit (m/s^2); deceleration is the controller's.
        stop_distance: the walk ends this close to the human's front (m; about 0.75 m centre to centre).
        drift_rate: per second, the chance that a drift starts; drift_yaw_rate: its yaw-rate bias range (rad/s);
            drift_s: its duration range (s).
        max_time: a walk to the human that has not ended by then fails (s).
        look_s: how long the operator turns on the spot to look around where a search leads nowhere
            (``ReactiveParams.look_s``; 0: walks on to the next search point instead).
        search: how the operator chooses where to search while it has not seen the human (``ReactiveParams.search``:
            "kept", "ahead" or "farthest").
        look_away_rate: beyond the paper, per second while the human is remembered out of view (the controller's
            "memory" mode), the chance that the operator looks away: it turns at ``look_away_yaw_rate`` for
            ``look_away_s``, whatever the controller would (a turn of 50-110 degrees, walking on), then the
            controller turns it back towards where the human was seen.
            The operator's own walks come to a remembered human beside them by walking past; a policy that turns
            away from a human it has just seen reaches that state by turning, and these walks show the way back
            from it (0 = off, the walks unchanged).
        look_away_yaw_rate, look_away_s: the look-away's yaw-rate range (rad/s) and duration range (s).
    """

    radius: float = 0.35
    margin: float = 0.15
    max_yaw_rate: float = 1.5
    accel: float = 0.8
    stop_distance: float = 0.5
    drift_rate: float = 0.05
    drift_yaw_rate: tuple[float, float] = (0.4, 0.9)
    drift_s: tuple[float, float] = (0.5, 1.2)
    max_time: float = 60.0
    look_s: float = 4.0
    search: str = "kept"
    look_away_rate: float = 0.0
    look_away_yaw_rate: tuple[float, float] = (1.0, 1.5)
    look_away_s: tuple[float, float] = (0.9, 1.3)

    def __post_init__(self) -> None:
        for name in ("radius", "max_yaw_rate", "accel", "stop_distance", "max_time"):
            if not getattr(self, name) > 0:
                raise ValueError(f"OperatorParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.drift_rate < 0 or self.margin < 0 or not self.look_s >= 0:
            raise ValueError(
                "OperatorParams: drift_rate, margin and look_s must be >= 0, got "
                f"{self.drift_rate}, {self.margin}, {self.look_s}"
            )
        if self.search not in SEARCHES:
            raise ValueError(f"OperatorParams.search must be one of {SEARCHES}, got {self.search!r}")
        if not self.look_away_rate >= 0:
            raise ValueError(f"OperatorParams.look_away_rate must be >= 0 per second, got {self.look_away_rate!r}")


class Operator:
    """Walks demonstrations by the map-free controller on what its own camera senses.

    Args:
        walker: the person's walking parameters (speed range, heights, jitter, durations, start heading).
        params: the operator's own parameters.
        intrinsics: the camera the frames are rendered with.
        rate_hz: frame rate; one decision per frame.
    """

    def __init__(
        self, walker: WalkerParams, params: OperatorParams, intrinsics: Intrinsics, rate_hz: float = 10.0
    ) -> None:
        self.w, self.p, self.intrinsics = walker, params, intrinsics
        self.dt = 1.0 / rate_hz
        self.demonstrator = Demonstrator(walker, rate_hz)  # start poses

    def start(self, world: World, rng: np.random.Generator) -> np.ndarray | None:
        """A start pose for a walk to the human (about ``duration_range`` away, most often facing the human)."""
        cruise = float(np.mean(self.w.cruise_range))
        chosen = self.demonstrator.choose_start(world, rng, rng.uniform(*self.w.duration_range) * cruise * 0.8)
        return None if chosen is None else chosen[0]

    def walk(
        self,
        world: World,
        rng: np.random.Generator,
        start: np.ndarray,
        sense: Sense,
        task: str = "target",
        student: Student | None = None,
    ) -> Walk | None:
        """One walk from ``start``; ``sense`` renders and detects each frame (it is called once per frame).

        Args:
            world: the world (its human walks as ``world.step(t)`` is called; removed for "explore").
            rng: the walk's random generator (speed, heights, jitter, drifts, duration).
            start: (3,) start pose.
            sense: the camera and the detector (see :data:`Sense`).
            task: "target" (to the human) or "explore" (searching, no human).
            student: a trained policy that drives parts of the walk (:mod:`viden.demos.student`); its segments
                are recorded in ``Walk.frames["demonstrated"]`` (False: the policy drove the step from that frame).
                It draws from its own generator, so a walk without one is unchanged.

        Returns:
            The walk with its recorded frames (``Walk.frames``: depth, target, bbox and, with a student,
            demonstrated), or None when a walk to the human did not end within ``max_time``.
        """
        w, p, dt = self.w, self.p, self.dt
        cruise = float(rng.uniform(*w.cruise_range))
        params = ReactiveParams(
            radius=p.radius,
            margin=p.margin,
            max_speed=cruise,
            max_yaw_rate=p.max_yaw_rate,
            stop_distance=p.stop_distance,
            look_s=p.look_s,
            search=p.search,
            dt=dt,
        )
        controller = ReactiveController(params, self.intrinsics, float(np.mean(w.height_range)))
        yaw_noise = SmoothNoise(math.radians(w.yaw_jitter_deg), w.yaw_jitter_tau, dt, rng)
        h_noise = SmoothNoise(w.height_var, w.height_tau, dt, rng)
        lo, hi = w.height_range
        h0 = float(rng.uniform(lo + 2 * w.height_var, hi - 2 * w.height_var))
        duration = float(rng.uniform(*w.duration_range)) if task == "explore" else p.max_time
        body = np.asarray(start, dtype=np.float64).copy()  # where the operator is and faces (no hand jitter)
        speed, drift_until, drift = 0.0, -1.0, 0.0
        rows, depth, target, bbox, demonstrated = [], [], [], [], []
        if student is not None:
            student_rng = np.random.default_rng(rng.integers(2**63))
            student.begin(student_rng, h0)
        dwell, ended = 0.0, False
        look_rng = rng.spawn(1)[0] if p.look_away_rate > 0 else None  # spawning draws nothing from rng
        look_until, look_turn = -1.0, 0.0
        for k in range(round(duration / dt) + 1):
            t = k * dt
            world.step(t)
            height = float(np.clip(h0 + h_noise.step(), lo, hi))
            camera = np.array([body[0], body[1], wrap_angle(body[2] + yaw_noise.step())])
            frame, seen, box = sense(camera, height, t)
            human = world.target_xy if task == "target" else np.full(2, np.nan)
            rows.append((t, *camera, height, *human))
            depth.append(frame)
            target.append(np.full(2, np.nan) if seen is None else seen)
            bbox.append(np.full(4, np.nan) if box is None else box)
            controller.camera_height = height
            plan = controller.step(frame, t, seen, camera)
            dwell = dwell + dt if plan.mode == "arrived" and task == "target" else 0.0
            if dwell >= w.dwell:
                ended = True
                break
            driven = None if student is None else student.plan(frame, t, seen, box, camera)
            # one frame along the plan at an acceleration-limited speed, then the drift, if one is on
            moved = None
            if student is not None and student.driving(t, student_rng):
                speed = min(cruise, speed + p.accel * dt)
                moved = None if driven is None else se2_compose(camera, _step_at(driven, speed * dt))
                if moved is None or world.clearance(moved[:2], include_target=False) < student.p.takeover_m:
                    student.take_over()  # the policy stopped, or its step comes too close: the operator walks on
                    moved = None
            demonstrated.append(moved is None)
            if moved is None:
                speed = min(controller.speed, speed + p.accel * dt)
                step = _step_at(plan.waypoints, speed * dt)
                if t >= drift_until and rng.random() < p.drift_rate * dt:
                    drift_until = t + float(rng.uniform(*p.drift_s))
                    drift = float(rng.choice([-1.0, 1.0]) * rng.uniform(*p.drift_yaw_rate))
                if t < drift_until:
                    step[2] += drift * dt
                if look_rng is not None:  # its own stream: the walk's other draws are those of a walk without it
                    if t >= look_until and plan.mode == "memory" and look_rng.random() < p.look_away_rate * dt:
                        look_until = t + float(look_rng.uniform(*p.look_away_s))
                        look_turn = float(look_rng.choice([-1.0, 1.0]) * look_rng.uniform(*p.look_away_yaw_rate))
                    if t < look_until:  # it turns its way, whatever the controller would
                        step[2] = look_turn * dt
                moved = se2_compose(camera, step)
            body = np.array([moved[0], moved[1], wrap_angle(moved[2] - (camera[2] - body[2]))])
        if task == "target" and not ended:
            return None
        a = np.array(rows, dtype=np.float64)
        frames = {"depth": np.stack(depth), "target": np.array(target), "bbox": np.array(bbox)}
        if student is not None:  # the last frame's step was never taken: the operator's, as the walk ended
            frames["demonstrated"] = np.array([*demonstrated, True][: len(depth)], dtype=bool)
        return Walk(
            stamp=a[:, 0], pose=a[:, 1:4], height=a[:, 4], human=a[:, 5:7], task=task, cruise=cruise, frames=frames
        )


def _step_at(waypoints: np.ndarray, distance: float) -> np.ndarray:
    """(3,) one frame along a plan (h, 3): the point ``distance`` metres on, with the plan's first yaw."""
    wp = np.vstack([np.zeros(3), waypoints])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(wp[:, :2], axis=0).T))])
    d = min(max(distance, 0.0), s[-1])
    return np.array([np.interp(d, s, wp[:, 0]), np.interp(d, s, wp[:, 1]), waypoints[0, 2]])
