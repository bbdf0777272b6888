"""A demo's non-image arrays with the look-ups that windows, goals and memories need, precomputed once."""

from __future__ import annotations

import numpy as np

from viden.geometry import to_world


class DemoTrack:
    """One demo's non-image arrays, with the look-ups that windows need precomputed.

    Args:
        pose: (T, 3) odometry (x, y, yaw).
        target: (T, 2) target in each frame's body frame, NaN (or anything) where unseen.
        target_visible: (T,) bool.
        stamp: (T,) seconds.
        task: "target" or "explore"; explore demos never get a goal.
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
    ):
        self.pose = np.asarray(pose, dtype=np.float64)
        target = np.asarray(target, dtype=np.float64)
        self.seen = np.asarray(target_visible, dtype=bool) & np.isfinite(target).all(axis=-1)  # (T,)
        self.target = np.where(self.seen[:, None], target, 0.0)  # (T, 2) zeros where unseen
        self.target_world = to_world(self.pose, self.target)  # (T, 2), meaningful where seen
        self.seen_idx = np.flatnonzero(self.seen)  # sorted frame indices with a detection
        self.stamp = np.asarray(stamp, dtype=np.float64)
        self.task = task
        self.label_end = label_ends(len(self.pose), demonstrated)  # (T,) int64

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], task: str = "target") -> DemoTrack:
        """Builds a track from ``DemoFile.arrays(...)`` (keys pose, target, target_visible, stamp and, where the
        demo has it, demonstrated)."""
        a = arrays
        return cls(a["pose"], a["target"], a["target_visible"], a["stamp"], task, a.get("demonstrated"))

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
