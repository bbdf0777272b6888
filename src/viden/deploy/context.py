"""The runner's state between camera frames: the context buffer, the detection memory and the goal.

- **Context**: the policy was trained on the current frame plus C past frames ``spacing`` frames apart
  (``viden.data.windows``). Live frames arrive late, early or not at all, so for each wanted past stamp
  ``t - k * spacing / rate`` the buffered frame with the nearest stamp is used; before enough history
  exists that is the oldest frame, as training clamps indices to frame 0. Each frame is stored with
  its encoder outputs (token and depth-CNN features), computed once when it arrives.
- **Memory**: the rule of ``viden.data.memory``: the latest frame at or before now in which the target
  was detected, if at most ``max_age`` seconds old; its frame (depth and features), its target expressed
  in the current body frame (through odometry when given) and its age. Without one, every memory input
  is zero.
- **Gate** (``target_gate_m`` > 0, beyond the paper): a sighting that ``viden.detection.occluder_sighting``
  takes for something in front of the person (metres nearer than the last accepted one, farther from it than
  a person walks) is not remembered and not a goal: the frame counts as one without a detection, as training's
  ``DemoTrack`` with the same ``target_gate_m`` counts it.
- **Goal**: ``geometry.place_goal(s_t, lambda)`` when the target is seen now (``viden.data.goals``).
  When it is not seen now, training still gives a goal whenever the target is detected later in the
  demo (the goal's source frame is the detection nearest to t*, at or after t), so the runner's best
  equivalent is the memory's target, placed the same way; with no fresh memory the goal is masked.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from viden.detection import occluder_sighting
from viden.geometry import place_goal, to_body, to_world


@dataclass
class Frame:
    """One buffered camera frame.

    Attributes:
        stamp: seconds.
        depth: (1, H, W) float32 normalised depth (depth / max_depth, 0 = invalid).
        target: (2,) float32 target in this frame's body frame; zeros when unseen.
        seen: whether the target was detected in this frame.
        tokens: (D,) float32 frame token from the encoder, or None when not cached.
        features: (D,) float32 depth-CNN features from the encoder (the memory token's input), or None.
    """

    stamp: float
    depth: np.ndarray
    target: np.ndarray
    seen: bool
    tokens: np.ndarray | None = None
    features: np.ndarray | None = None


class ContextBuffer:
    """Recent frames, and the selection of the C + 1 context frames for a stamp.

    Args:
        offsets: (C+1,) seconds before now of the wanted context frames, oldest first, last 0.
        tolerance: extra seconds of history kept beyond the oldest offset.
    """

    def __init__(self, offsets: list[float], tolerance: float = 0.05):
        self.offsets = np.asarray(offsets, dtype=np.float64)
        self.keep = float(self.offsets.max()) + tolerance
        self.frames: list[Frame] = []

    def reset(self) -> None:
        self.frames = []

    @property
    def last_stamp(self) -> float | None:
        return self.frames[-1].stamp if self.frames else None

    def add(self, frame: Frame) -> None:
        """Appends a frame (stamps must increase) and forgets frames older than the context needs."""
        if self.frames and frame.stamp <= self.frames[-1].stamp:
            raise ValueError(f"ContextBuffer: stamp {frame.stamp} is not after the last one {self.frames[-1].stamp}")
        self.frames.append(frame)
        oldest = frame.stamp - self.keep
        while len(self.frames) > 1 and self.frames[1].stamp <= oldest:
            self.frames.pop(0)  # frames[0] may stay as the oldest one still needed
        while self.frames[0].stamp < oldest - self.keep:  # only after a long gap: history is useless
            self.frames.pop(0)

    def select(self, stamp: float) -> list[Frame]:
        """The C + 1 context frames for ``stamp``, oldest first: for each wanted stamp the nearest frame.

        Ties go to the older frame. Before enough history exists the oldest frame is repeated.
        """
        if not self.frames:
            raise ValueError("ContextBuffer.select: no frames yet")
        stamps = np.array([f.stamp for f in self.frames])
        wanted = stamp - self.offsets  # (C+1,)
        idx = np.abs(stamps[None, :] - wanted[:, None]).argmin(axis=1)  # first minimum = older on ties
        return [self.frames[i] for i in idx]


@dataclass
class MemoryInputs:
    """The memory token's inputs at one step (float32).

    Attributes:
        frame: the last detection's frame (its depth and features); None when there is no memory.
        target: (2,) its target in the current body frame; zeros when none.
        age: seconds since it; 0 when none.
        valid: 1.0 = a memory exists.
    """

    frame: Frame | None
    target: np.ndarray
    age: float
    valid: float


class DetectionMemory:
    """The last detection (its frame, odometry pose and stamp), queried with the training rule.

    Args:
        max_age: seconds; older memories are absent (``None`` = no limit).
        gate_m: metres; > 0: :meth:`occluded` takes a sighting this much nearer than the last one (and farther from
            it than a person walks) for an occluder (``viden.detection.occluder_sighting``); 0 = never.
    """

    def __init__(self, max_age: float | None, gate_m: float = 0.0):
        self.max_age = max_age
        self.gate_m = float(gate_m)
        self.reset()

    def reset(self) -> None:
        self._frame: Frame | None = None
        self._target_world: np.ndarray | None = None  # in the odometry frame (or the body frame then)
        self._pose: np.ndarray | None = None
        self._stamp = 0.0

    def update(self, frame: Frame, odom: np.ndarray | None) -> None:
        """Remembers a frame with a detection (its ``target`` in its body frame) and the (3,) odometry or None."""
        self._frame = frame
        self._pose = None if odom is None else np.asarray(odom, dtype=np.float64)
        t = np.asarray(frame.target, dtype=np.float64)
        self._target_world = t if self._pose is None else to_world(self._pose, t)
        self._stamp = float(frame.stamp)

    def occluded(self, target: np.ndarray, stamp: float, odom: np.ndarray | None) -> bool:
        """Whether the sighting ``target`` (body frame) at ``stamp`` is taken for an occluder in front of the
        person, against the last remembered detection whatever its age (the training rule's)."""
        if self.gate_m <= 0 or self._target_world is None:
            return False
        remembered = self._target_world
        if self._pose is not None:
            remembered = to_body(np.asarray(self._pose if odom is None else odom, dtype=np.float64), remembered)
        return occluder_sighting(remembered, float(stamp - self._stamp), target, self.gate_m)

    def query(self, stamp: float, odom: np.ndarray | None) -> MemoryInputs:
        """The memory inputs at ``stamp`` with the current odometry pose (None = assume no motion)."""
        age = float(stamp - self._stamp)
        if self._frame is None or (self.max_age is not None and age > self.max_age):
            return MemoryInputs(None, np.zeros(2, np.float32), 0.0, 0.0)
        target = self._target_world
        if self._pose is not None and odom is not None:
            target = to_body(np.asarray(odom, dtype=np.float64), self._target_world)
        elif self._pose is not None:  # odometry stopped: keep the detection's own body-frame position
            target = to_body(self._pose, self._target_world)
        return MemoryInputs(self._frame, np.asarray(target, np.float32), age, 1.0)


def deploy_goal(target: np.ndarray | None, memory: MemoryInputs, lam: float) -> tuple[np.ndarray, float]:
    """The intermediate goal at deployment.

    Args:
        target: (2,) the target seen now (body frame), or None.
        memory: the memory inputs of this step.
        lam: lambda, metres.

    Returns:
        goal (2,) float32 (zeros when masked) and goal_mask (1.0 = hidden).
    """
    if target is not None:
        return place_goal(np.asarray(target, np.float64), lam).astype(np.float32), 0.0
    if memory.valid > 0.5:
        return place_goal(memory.target.astype(np.float64), lam).astype(np.float32), 0.0
    return np.zeros(2, np.float32), 1.0
