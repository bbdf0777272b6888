"""The memory token's input: the most recent detection of the target, at or before the current frame.

Rule (the same in training and deployment): the memory at frame t is the latest frame k <= t in which
the target was detected, provided it is at most ``max_age`` seconds old. It holds

- the depth frame k,
- the target of frame k expressed in the body frame at t (via the poses: body k -> world -> body t),
- its age, stamp[t] - stamp[k] seconds,

and memory_valid = 1. Without such a frame (never seen yet, or older than ``max_age``) the memory is
explicitly absent: memory_valid = 0 and every memory input is zero.

When the target is seen now (k = t) the memory is the current frame with age 0. That keeps one rule
with no switch tied to ``target_seen`` (the policy's target dropout hides the context's detections, and
the memory then still tells where the target was last seen, as it does when a real detection drops
out), and a deployment runner only has to keep its latest detection, its depth frame and its pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viden.data.track import DemoTrack
from viden.geometry import to_body


@dataclass
class Memory:
    """The memory of one window (float32 arrays).

    Attributes:
        index: frame k of the memory's depth; -1 when there is no memory.
        target: (2,) target of frame k in the body frame at t; zeros when none.
        age: () seconds since frame k; 0 when none.
        valid: () 1 = memory exists.
    """

    index: int
    target: np.ndarray
    age: np.ndarray
    valid: np.ndarray


def find_memory(track: DemoTrack, t: int, max_age: float | None) -> Memory:
    """The memory at frame ``t`` of ``track`` (see the module docstring); ``max_age=None`` = no limit."""
    pos = int(np.searchsorted(track.seen_idx, t, side="right")) - 1
    if pos >= 0:
        k = int(track.seen_idx[pos])
        age = float(track.stamp[t] - track.stamp[k])
        if max_age is None or age <= max_age:
            target = to_body(track.pose[t], track.target_world[k]).astype(np.float32)
            return Memory(k, target, np.float32(age), np.float32(1.0))
    return Memory(-1, np.zeros(2, np.float32), np.float32(0.0), np.float32(0.0))
