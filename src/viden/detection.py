"""A detection: one object's box in an image, as every detector of the project returns it.

Real detectors (``viden.demos.detect``: OpenCV HOG, a user's YOLO model) and the simulator's
(``viden.sim.detector.SimDetector``) all give :class:`Detection`; the target s_t is then located in the
depth image by ``viden.demos.target.target_from_box``, on recordings, in synthesis and on the robot alike.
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
