"""A detection: one object's box in an image, as every detector of the project returns it.

Real detectors (``viden.demos.detect``: OpenCV HOG, a user's YOLO model) and the simulator's
(``viden.sim.detector.SimDetector``) all give :class:`Detection`; the target s_t is then located in the
depth image by ``viden.demos.target.target_from_box``, on recordings, in synthesis and on the robot alike.
:func:`occluder_sighting` is the rule that takes a located target for something in front of the person.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Detection:
    """One detected object.

    Attributes:
        box: (4,) float32 (u_min, v_min, u_max, v_max) pixels of the image it was detected in.
        score: detector confidence (detector-specific scale; higher is surer).
        label: class name, e.g. "person".
    """

    box: np.ndarray = field(repr=False)
    score: float
    label: str = "person"

    def __post_init__(self) -> None:
        object.__setattr__(self, "box", np.asarray(self.box, dtype=np.float32).reshape(4))


PERSON_SPEED = 1.5  # m/s: the fastest a remembered person is taken to have walked since (the gate's allowance)


def occluder_sighting(remembered: np.ndarray, age: float, seen: np.ndarray, gate_m: float) -> bool:
    """Whether a located target is taken for something in front of the person rather than the person.

    The target is located at the nearest depth cluster in the centre of the detector's box
    (``viden.demos.target.target_from_box``); where a tree or a post hides part of a person the detector still
    boxes, that cluster is the occluder, metres nearer. A sighting is such an occluder when it lies more than
    ``gate_m`` nearer than the remembered one and farther from it than a person walks in the time between
    (``gate_m + PERSON_SPEED * age``). The rule is the same in training (``viden.data.track.DemoTrack``), in the
    runner (``viden.deploy.context.DetectionMemory``) and in the operator's controller
    (``viden.demos.reactive.ReactiveParams.target_gate_m``).

    Args:
        remembered: (2,) the last accepted sighting, in the current body frame.
        age: seconds since it.
        seen: (2,) the sighting of this frame, in the same frame.
        gate_m: metres; 0 = no gate (every sighting is the person).
    """
    if gate_m <= 0:
        return False
    remembered, seen = np.asarray(remembered, np.float64), np.asarray(seen, np.float64)
    nearer = float(np.hypot(*remembered)) - float(np.hypot(*seen))
    return nearer > gate_m and float(np.hypot(*(seen - remembered))) > gate_m + PERSON_SPEED * max(0.0, float(age))
