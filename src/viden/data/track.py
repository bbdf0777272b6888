"""A demo's non-image arrays with the look-ups that windows, goals and memories need, precomputed once."""

from __future__ import annotations

import numpy as np

from viden.detection import occluder_sighting
from viden.geometry import to_body, to_world


def gate_sightings(
    pose: np.ndarray, target: np.ndarray, seen: np.ndarray, stamp: np.ndarray, gate_m: float
) -> np.ndarray:
    """(T,) bool: ``seen`` less the sightings :func:`occluder_sighting` takes for occluders, frame by frame.

    Causal, as the runner sees them: each sighting is compared with the last accepted one (moved into its body
    frame by the poses), whatever its age. ``target`` (T, 2) in each frame's body frame; ``pose`` (T, 3).
    """
    kept = np.asarray(seen, dtype=bool).copy()
    if gate_m <= 0:
        return kept
    world = to_world(pose, np.where(kept[:, None], target, 0.0))
    last = -1
    for t in np.flatnonzero(kept):
        if last >= 0:
            remembered = to_body(pose[t], world[last])
            if occluder_sighting(remembered, float(stamp[t] - stamp[last]), target[t], gate_m):
                kept[t] = False
                continue
        last = int(t)
    return kept


class DemoTrack:
    """One demo's non-image arrays, with the look-ups that windows need precomputed.

    Args:
        pose: (T, 3) odometry (x, y, yaw).
        target: (T, 2) target in each frame's body frame, NaN (or anything) where unseen.
        target_visible: (T,) bool.
        stamp: (T,) seconds.
        task: "target" or "explore"; explore demos never get a goal.
        target_gate_m: metres; > 0 drops the sightings :func:`occluder_sighting` takes for something in front of
            the person (0: every sighting counts, the paper's rule).
        demonstrated: (T,) bool, the step from frame t to t + 1 is the demonstrator's (the demo file's optional
            dataset); None = every step is. ``label_end[t]`` is then the last frame whose pose a window at t may
            take as a label: the frame before the first step from t on that is not the demonstrator's.
    """

    def __init__(
        self,
        pose: np.ndarray,
        target: np.ndarray,
        target_visible: np.ndarray,
        stamp: np.ndarray,
        task: str = "target",
        demonstrated: np.ndarray | None = None,
        target_gate_m: float = 0.0,
    ):
        self.pose = np.asarray(pose, dtype=np.float64)
        target = np.asarray(target, dtype=np.float64)
        self.stamp = np.asarray(stamp, dtype=np.float64)
        self.seen = np.asarray(target_visible, dtype=bool) & np.isfinite(target).all(axis=-1)  # (T,)
        self.seen = gate_sightings(
            self.pose, np.where(self.seen[:, None], target, 0.0), self.seen, self.stamp, target_gate_m
        )
        self.target = np.where(self.seen[:, None], target, 0.0)  # (T, 2) zeros where unseen
        self.target_world = to_world(self.pose, self.target)  # (T, 2), meaningful where seen
        self.seen_idx = np.flatnonzero(self.seen)  # sorted frame indices with a detection
        self.task = task
        self.label_end = label_ends(len(self.pose), demonstrated)  # (T,) int64

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], task: str = "target", target_gate_m: float = 0.0) -> DemoTrack:
        """Builds a track from ``DemoFile.arrays(...)`` (keys pose, target, target_visible, stamp and, where the
        demo has it, demonstrated)."""
        a = arrays
        return cls(a["pose"], a["target"], a["target_visible"], a["stamp"], task, a.get("demonstrated"), target_gate_m)

    def __len__(self) -> int:
        return int(self.pose.shape[0])


def label_ends(length: int, demonstrated: np.ndarray | None = None) -> np.ndarray:
    """(T,) int64: for each frame t, the last frame a label from t may reach by the demonstrator's own steps.

    That is the first frame k >= t whose step to k + 1 is not the demonstrator's (``demonstrated[k]`` False), or the
    demo's last frame; ``label_end[t] == t`` where the step from t itself is not (no label at all).
    """
    last = np.full(length, length - 1, dtype=np.int64)
    if demonstrated is None:
        return last
    d = np.asarray(demonstrated, dtype=bool).reshape(-1)
    if d.shape[0] != length:
        raise ValueError(f"demonstrated has {d.shape[0]} frames, the demo {length}")
    nxt = length - 1
    for k in range(length - 1, -1, -1):  # the nearest non-demonstrated step at or after k
        if not d[k]:
            nxt = k
        last[k] = nxt
    return last
