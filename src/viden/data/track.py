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
    """

    def __init__(
        self, pose: np.ndarray, target: np.ndarray, target_visible: np.ndarray, stamp: np.ndarray, task: str = "target"
    ):
        self.pose = np.asarray(pose, dtype=np.float64)
        target = np.asarray(target, dtype=np.float64)
        self.seen = np.asarray(target_visible, dtype=bool) & np.isfinite(target).all(axis=-1)  # (T,)
        self.target = np.where(self.seen[:, None], target, 0.0)  # (T, 2) zeros where unseen
        self.target_world = to_world(self.pose, self.target)  # (T, 2), meaningful where seen
        self.seen_idx = np.flatnonzero(self.seen)  # sorted frame indices with a detection
        self.stamp = np.asarray(stamp, dtype=np.float64)
        self.task = task

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], task: str = "target") -> DemoTrack:
        """Builds a track from ``DemoFile.arrays(...)`` (keys pose, target, target_visible, stamp)."""
        return cls(arrays["pose"], arrays["target"], arrays["target_visible"], arrays["stamp"], task)

    def __len__(self) -> int:
        return int(self.pose.shape[0])
