"""A trained policy in the operator's loop: student-driven synthesis (data aggregation, beyond the paper).

Imitation shows the policy the operator's states only. A policy that strays from them (cuts round a hedge's end
too close, turns back towards a corridor it should go round) reaches states no demo shows, and nothing taught it
the way back. With a student (``data.synth.student.checkpoint``) the synthesizer lets a trained checkpoint drive
the operator's walk at times, DAgger-style (Ross et al., 2011) with the operator taking over:

- a walk begins with the student driving with probability ``start_prob`` (where a trial's first choice is made),
  and later a student segment begins with probability ``rate`` per second;
- a segment lasts ``drive_s`` seconds (a uniform range), or ends early when the policy stops or its next step
  would bring the walker within ``takeover_m`` of an obstacle or the fence: the operator takes over there;
- the operator's controller and the policy see every frame all along (their obstacle memories, the operator's
  search and the policy's context follow the whole walk, whoever drives);
- the steps the policy drove are recorded as not demonstrated (the demo file's ``demonstrated``): no label holds
  them (:func:`viden.data.track.label_ends`), so the labels of the frames after a segment are the operator's way
  on from where the policy left it.

The policy runs as it runs on the robot (:class:`viden.deploy.runner.PolicyRunner`, eager, one thread, no step
timeout), on the demo camera's frames at the walk's camera height (pitch 0), its detections and its true poses as
odometry. The walker
follows the executed plan at its own speed (the operator's cruise speed and acceleration).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROBOT = "go2"


@dataclass(frozen=True)
class StudentParams:
    """How a trained policy drives parts of the synthesized walks.

    Attributes:
        checkpoint: the policy's Lightning checkpoint (``train.py``'s ``checkpoints/last.ckpt``).
        rate: per second, the chance that a student segment begins while the operator drives.
        start_prob: the chance that a walk begins with a student segment.
        drive_s: (min, max) seconds a segment lasts (uniform).
        takeover_m: the operator takes over before a step that would bring the walker's centre this close to an
            obstacle or the fence (m; the operator's footprint radius is 0.35 m).
        robot: the robot whose limits the runner's plans keep (``conf/robot/<name>.yaml``; its camera height and
            pitch are replaced by the walk's).
        ema: run the checkpoint's EMA weights (as ``eval.py`` does).
        planner: the function that builds the policy's runner from these settings, by its dotted path (as a Hydra
            ``_target_``): the deploy layer's :func:`viden.deploy.student.runner`, which this package does not
            import.
    """

    checkpoint: str
    rate: float = 0.1
    start_prob: float = 0.5
    drive_s: tuple[float, float] = (1.0, 3.0)
    takeover_m: float = 0.45
    robot: str = ROBOT
    ema: bool = True
    planner: str = "viden.deploy.student.runner"

    def __post_init__(self) -> None:
        object.__setattr__(self, "drive_s", tuple(float(v) for v in self.drive_s))
        if not Path(self.checkpoint).is_file():
            raise FileNotFoundError(f"data.synth.student.checkpoint: {self.checkpoint} is not a file")
        if not self.rate >= 0 or not 0.0 <= self.start_prob <= 1.0:
            raise ValueError(
                f"data.synth.student: rate must be >= 0 per second and start_prob in [0, 1], got {self.rate}, "
                f"{self.start_prob}"
            )
        lo, hi = self.drive_s
        if len(self.drive_s) != 2 or not 0 < lo <= hi:
            raise ValueError(
                f"data.synth.student.drive_s must be (min, max) seconds with 0 < min <= max, got {self.drive_s}"
            )
        if not self.takeover_m > 0:
            raise ValueError(f"data.synth.student.takeover_m must be > 0 metres, got {self.takeover_m}")

    @classmethod
    def from_dict(cls, spec: dict | StudentParams | None) -> StudentParams | None:
        """From ``data.synth.student`` (None, or a mapping whose ``checkpoint`` is null: no student)."""
        if spec is None or isinstance(spec, StudentParams):
            return spec
        spec = dict(spec)
        if not spec.get("checkpoint"):
            return None
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(spec) - fields)
        if unknown:
            raise ValueError(f"data.synth.student: unknown keys {unknown}; known: {sorted(fields)}")
        spec["checkpoint"] = str(Path(spec["checkpoint"]).resolve())
        return cls(**spec)

    def source_fields(self) -> dict:
        """What the synthesized file's ``source`` records of the student (the checkpoint by its bytes)."""
        d = dataclasses.asdict(self)
        with open(self.checkpoint, "rb") as f:
            d["checkpoint"] = hashlib.file_digest(f, "sha256").hexdigest()
        d["drive_s"] = list(self.drive_s)
        return d


_RUNNERS: dict[tuple[str, str, bool], object] = {}  # per process: the checkpoint's runner, built once


class Student:
    """A checkpoint's runner that drives parts of one walk after another (:class:`StudentParams`).

    Args:
        params: the student's settings.
        dt: the walk's frame period (s).
    """

    def __init__(self, params: StudentParams, dt: float) -> None:
        self.p, self.dt = params, float(dt)
        self.runner = _runner(params)
        self.base = self.runner.settings
        self.until = -1.0  # the stamp the current segment ends at (-1: the operator drives)

    def begin(self, rng: np.random.Generator, camera_height: float) -> None:
        """Starts a walk: a fresh runner state at this camera height, and whether the student drives first."""
        self.runner.settings = dataclasses.replace(self.base, camera_height=float(camera_height), camera_pitch=0.0)
        self.runner.seed = int(rng.integers(2**31))
        self.runner.reset()
        self.until = self._length(rng) if rng.random() < self.p.start_prob else -1.0

    def _length(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(*self.p.drive_s))

    def plan(
        self, depth: np.ndarray, t: float, target: np.ndarray | None, box: np.ndarray | None, pose: np.ndarray
    ) -> np.ndarray | None:
        """The policy's step on this frame: its executed waypoints (n, 3) in the camera's frame, or None (it
        stopped). Call it on every frame of the walk, so that its context and memory follow the walk."""
        out = self.runner.step(depth, t, target=target, box=None if target is not None else box, odom=pose)
        return None if out.stop else np.asarray(out.waypoints, np.float64)

    def driving(self, t: float, rng: np.random.Generator) -> bool:
        """Whether the student drives the step from stamp ``t``: in a segment, or one begins now."""
        if t < self.until:
            return True
        if self.p.rate > 0 and rng.random() < -math.expm1(-self.p.rate * self.dt):
            self.until = t + self._length(rng)
            return True
        return False

    def take_over(self) -> None:
        """The operator takes over: the current segment ends."""
        self.until = -1.0


def _runner(params: StudentParams):
    """The checkpoint's runner of this process (built by ``params.planner``, once), on one torch thread: the
    synthesizer's workers run side by side, and one thread gives the same walks for any number of them
    (:func:`viden.demos.synth.synthesize` gives the calling process its thread count back)."""
    import torch

    torch.set_num_threads(1)
    key = (params.checkpoint, params.robot, params.ema, params.planner)
    if key not in _RUNNERS:
        module, _, name = params.planner.rpartition(".")
        try:
            build = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError, ValueError) as e:
            raise ValueError(f"data.synth.student.planner: cannot import {params.planner!r} ({e})") from e
        _RUNNERS[key] = build(params)
    return _RUNNERS[key]
