"""One demonstration in memory: the record that the demo file stores and every importer produces.

The demo file's layout is in ``docs/design.md#demo-file`` (and ``viden info --schema``). Units: metres,
radians, seconds; depth in metres in memory (uint16 millimetres on disk, 0 = invalid).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TASKS = ("target", "explore")


@dataclass
class Demo:
    """A demonstration P_i = {(I_t, o_t, s_t)} of T frames.

    Attributes:
        demo_id: name of the demo's group in the file (letters, digits, ``_`` and ``-``).
        depth: (T, H, W) float32 metres, 0 = invalid.
        pose: (T, 3) float64 odometry (x, y, yaw) w.r.t. the demo's start pose.
        target: (T, 2) float32 target in the body frame at each frame, NaN where unseen.
        target_visible: (T,) bool.
        stamp: (T,) float64 seconds.
        task: "target" (task-centric) or "explore" (task-agnostic).
        environment: free text, e.g. "outdoor", "indoor".
        source: where it came from, e.g. "sim", "rosbag:<file>", "viden-folder:<dir>".
        rgb: optional (T, H, W, 3) uint8.
        bbox: optional (T, 4) float32 (u_min, v_min, u_max, v_max) pixels, NaN where none.
        demonstrated: optional (T,) bool: the step from frame t to t + 1 is the demonstrator's own; False where
            something else drove it (the policy of a student-driven synthesis, ``viden.demos.student``), and the
            labels of earlier frames end at that step. Left out: every step is (the demos of a person).
        attrs: extra scalar attributes stored on the demo's group.
    """

    demo_id: str
    depth: np.ndarray
    pose: np.ndarray
    target: np.ndarray
    target_visible: np.ndarray
    stamp: np.ndarray
    task: str = "target"
    environment: str = "unknown"
    source: str = "unknown"
    rgb: np.ndarray | None = None
    bbox: np.ndarray | None = None
    demonstrated: np.ndarray | None = None
    attrs: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.pose.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.stamp[-1] - self.stamp[0]) if len(self) > 1 else 0.0
