"""Training windows: what one sample (demo i, time t) holds, computed from a demo's arrays (no depth).

A window is the paper's sequence O_j with its label T_j (section II-C):

- **depth context**: the current frame t and ``C`` past frames, ``spacing`` frames apart, oldest first.
  Indices before the demo's start are clamped to frame 0 (the first frame is repeated), so early
  windows are never dropped and never reach into another demo.
- **target context**: for every context frame, the target in that frame's own body frame and a seen
  flag; unseen -> position (0, 0) and flag 0.
- **labels**: poses t+1 .. t+h relative to the pose at t, (x, y, yaw) in the body frame at t.
  Past the demo's end the last pose is repeated and the step is masked (``waypoints_mask`` = 0); so past a
  step that was not the demonstrator's (``DemoTrack.label_end``: the policy drove it in a student-driven demo).
- **intermediate goal**: see :mod:`viden.data.goals`.   **memory**: see :mod:`viden.data.memory`.

Everything here is numpy on one demo at a time; :mod:`viden.data.dataset` adds depth frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from viden.data.goals import intermediate_goal, sample_goal_time
from viden.data.memory import find_memory
from viden.data.track import DemoTrack
from viden.geometry import se2_relative


@dataclass(frozen=True)
class WindowConfig:
    """How windows are cut from a demo.

    Attributes:
        context: C, the number of past frames besides the current one (paper's release: 2; default 4).
        spacing: frames between consecutive context frames (1 = consecutive camera frames).
        horizon: h, the number of label steps (paper: 32).
        min_future: smallest number of real (unpadded) label steps a window must have; 1 <= it <= h.
        goal_lambda: lambda, metres: the intermediate goal's largest distance (paper: 2.5 m).
        memory_max_age: seconds; an older last detection gives "no memory". ``None`` = no limit.
        target_gate_m: metres; beyond the paper: > 0 drops the sightings that ``viden.detection.occluder_sighting``
            takes for something in front of the person (from the memory and the goals' sources); 0 = every
            sighting counts (the paper).
    """

    context: int = 4
    spacing: int = 1
    horizon: int = 32
    min_future: int = 8
    goal_lambda: float = 2.5
    memory_max_age: float | None = 10.0
    target_gate_m: float = 0.0

    def __post_init__(self):
        if self.context < 0:
            raise ValueError(f"WindowConfig.context must be >= 0, got {self.context}")
        if self.spacing < 1:
            raise ValueError(f"WindowConfig.spacing must be >= 1 frame, got {self.spacing}")
        if self.horizon < 1:
            raise ValueError(f"WindowConfig.horizon must be >= 1, got {self.horizon}")
        if not 1 <= self.min_future <= self.horizon:
            raise ValueError(f"WindowConfig.min_future must be in [1, horizon={self.horizon}], got {self.min_future}")
        if self.goal_lambda <= 0:
            raise ValueError(f"WindowConfig.goal_lambda must be > 0 metres, got {self.goal_lambda}")
        if self.memory_max_age is not None and self.memory_max_age < 0:
            raise ValueError(f"WindowConfig.memory_max_age must be >= 0 s or None, got {self.memory_max_age}")
        gate = self.target_gate_m
        if isinstance(gate, bool) or not isinstance(gate, (int, float)) or not math.isfinite(gate) or gate < 0:
            raise ValueError(
                f"WindowConfig.target_gate_m (data.target_gate_m) must be a finite number >= 0 metres, got {gate!r}"
            )


@dataclass
class Window:
    """One sample without its depth images (numpy, float32 unless said).

    Attributes:
        context_idx: (C+1,) int64 frame indices of the depth context, oldest first, last = t.
        target: (C+1, 2) target per context frame in that frame's body frame; 0 where unseen.
        target_seen: (C+1,) 1 = detected.
        goal: (2,) intermediate goal in the body frame at t; 0 when masked.
        goal_mask: () 1 = no goal exists.
        memory_idx: int frame of the memory's depth, -1 when there is no memory.
        memory_target: (2,) the memory's target in the body frame at t; 0 when none.
        memory_age: () seconds since the memory's frame; 0 when none.
        memory_valid: () 1 = memory exists.
        waypoints: (h, 3) labels (x, y, yaw) in the body frame at t.
        waypoints_mask: (h,) 1 = real step, 0 = padding past the demo's end.
    """

    context_idx: np.ndarray
    target: np.ndarray
    target_seen: np.ndarray
    goal: np.ndarray
    goal_mask: np.ndarray
    memory_idx: int
    memory_target: np.ndarray
    memory_age: np.ndarray
    memory_valid: np.ndarray
    waypoints: np.ndarray
    waypoints_mask: np.ndarray


def context_indices(t: int, gaps: np.ndarray) -> np.ndarray:
    """Frame indices of the depth context ending at ``t``, oldest first, clamped to frame 0.

    Args:
        t: current frame.
        gaps: (C,) int frames between consecutive context frames, oldest gap first; a gap of 0
            repeats a frame (used by temporal jitter).

    Returns:
        (C+1,) int64 indices; the last one is ``t``.
    """
    gaps = np.asarray(gaps, dtype=np.int64)
    back = np.concatenate([np.cumsum(gaps[::-1])[::-1], [0]])  # (C+1,) frames before t
    return np.maximum(t - back, 0)


def default_gaps(cfg: WindowConfig) -> np.ndarray:
    """(C,) the configured spacing between every pair of context frames."""
    return np.full(cfg.context, cfg.spacing, dtype=np.int64)


def window_starts(length: int, cfg: WindowConfig, label_end: np.ndarray | None = None) -> np.ndarray:
    """Frames t of a demo of ``length`` frames that have at least ``min_future`` real label steps. (N,) int64.

    ``label_end``: (T,) the last frame a label from each t may reach (``DemoTrack.label_end``); None = the demo's
    last frame for every t.
    """
    if label_end is None:
        return np.arange(max(length - cfg.min_future, 0), dtype=np.int64)
    t = np.arange(length, dtype=np.int64)
    return t[np.asarray(label_end, dtype=np.int64) - t >= cfg.min_future]


def label_waypoints(
    pose: np.ndarray, t: np.ndarray | int, horizon: int, label_end: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Label trajectories: poses t+1 .. t+h relative to the pose at t, padded and masked at the demo's end.

    Args:
        pose: (T, 3) the demo's poses.
        t: int or (N,) start frames.
        horizon: h.
        label_end: (T,) the last frame a label from each t may reach (``DemoTrack.label_end``); steps past it are
            padded and masked like steps past the demo's end. None = the demo's last frame.

    Returns:
        waypoints ``(..., h, 3)`` float32 (x, y, yaw) in the body frame at t (the last real pose repeated past
        the end) and mask ``(..., h)`` float32 (1 = real step).
    """
    t = np.asarray(t, dtype=np.int64)
    idx = t[..., None] + np.arange(1, horizon + 1)  # (..., h)
    last = pose.shape[0] - 1 if label_end is None else np.asarray(label_end, dtype=np.int64)[t][..., None]
    rel = se2_relative(pose[t][..., None, :], pose[np.minimum(idx, last)])  # (..., h, 3)
    return rel.astype(np.float32), (idx <= last).astype(np.float32)


def make_window(
    track: DemoTrack, t: int, cfg: WindowConfig, rng: np.random.Generator, gaps: np.ndarray | None = None
) -> Window:
    """Cuts the window at frame ``t`` of ``track``.

    Args:
        track: the demo.
        t: current frame, ``0 <= t < len(track)``.
        cfg: window settings.
        rng: draws the goal time t*.
        gaps: (C,) context gaps (e.g. jittered by :mod:`viden.data.augment`); default ``cfg.spacing``.
    """
    if not 0 <= t < len(track):
        raise IndexError(f"make_window: t={t} outside the demo's {len(track)} frames")
    idx = context_indices(t, default_gaps(cfg) if gaps is None else gaps)
    seen = track.seen[idx]
    t_star = sample_goal_time(t, len(track), cfg.horizon, rng)
    goal, goal_mask = intermediate_goal(track, t, t_star, cfg.goal_lambda)
    mem = find_memory(track, t, cfg.memory_max_age)
    waypoints, mask = label_waypoints(track.pose, t, cfg.horizon, track.label_end)
    return Window(
        context_idx=idx,
        target=track.target[idx].astype(np.float32),
        target_seen=seen.astype(np.float32),
        goal=goal,
        goal_mask=goal_mask,
        memory_idx=mem.index,
        memory_target=mem.target,
        memory_age=mem.age,
        memory_valid=mem.valid,
        waypoints=waypoints,
        waypoints_mask=mask,
    )
