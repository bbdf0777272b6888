"""Person detectors behind one small interface: ``detect(rgb) -> list[Detection]``.

- :class:`HOGPersonDetector`: OpenCV's HOG + linear SVM people detector (no model file, CPU, always there).
- :class:`YOLODetector`: a user-supplied Ultralytics YOLO model from a local weights file (optional
  dependency, imported only when such a detector is built; nothing is ever downloaded). The paper used YOLOv5.

The simulator's detector (``viden.sim.detector.SimDetector``, from its ground truth) returns the same
:class:`~viden.detection.Detection`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from viden.detection import Detection


@runtime_checkable
class Detector(Protocol):
    """Anything that turns an (H, W, 3) uint8 RGB image into detections."""

    def detect(self, rgb: np.ndarray) -> list[Detection]: ...


def best_detection(detections: list[Detection], label: str = "person") -> Detection | None:
    """The highest-scoring detection of ``label``, or None."""
    hits = [d for d in detections if d.label == label]
    return max(hits, key=lambda d: d.score) if hits else None


class HOGPersonDetector:
    """OpenCV's default HOG people detector (Dalal-Triggs, 64x128 window).

    Args:
        score_threshold: minimum SVM score to keep a detection (OpenCV's weights; ~0.5 keeps clear people).
        win_stride: sliding-window stride in pixels.
        scale: image-pyramid step.
        min_height: upscale images smaller than this so that a person can fill a 128-pixel window.
    """

    def __init__(self, score_threshold: float = 0.5, win_stride: int = 8, scale: float = 1.05, min_height: int = 256):
        import cv2

        self._cv2 = cv2
        self.score_threshold = float(score_threshold)
        self.win_stride = (int(win_stride), int(win_stride))
        self.scale = float(scale)
        self.min_height = int(min_height)
        self._hog = cv2.HOGDescriptor()
        self._hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        """Detections of people in an (H, W, 3) uint8 RGB image, best first."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"HOGPersonDetector.detect expects (H, W, 3) uint8 RGB, got {rgb.dtype} {rgb.shape}")
        factor = max(1.0, self.min_height / rgb.shape[0])
        img = self._cv2.cvtColor(rgb, self._cv2.COLOR_RGB2BGR)
        if factor > 1.0:
            img = self._cv2.resize(img, None, fx=factor, fy=factor, interpolation=self._cv2.INTER_LINEAR)
        rects, weights = self._hog.detectMultiScale(img, winStride=self.win_stride, padding=(8, 8), scale=self.scale)
        out = []
        for (x, y, w, h), s in zip(np.asarray(rects).reshape(-1, 4), np.asarray(weights).reshape(-1)):
            if s >= self.score_threshold:
                out.append(Detection(np.array([x, y, x + w, y + h]) / factor, float(s), "person"))
        return sorted(out, key=lambda d: -d.score)


class YOLODetector:
    """A user's Ultralytics YOLO model loaded from a local file (never downloaded).

    Args:
        weights_path: a local ``.pt`` (or exported) Ultralytics model file.
        score_threshold: minimum confidence.
        labels: class names to keep (None keeps all).
        device: torch device string for inference.

    Raises:
        FileNotFoundError: the weights file does not exist.
        ImportError: the optional ``ultralytics`` package is not installed.
    """

    def __init__(
        self,
        weights_path: str | os.PathLike,
        score_threshold: float = 0.25,
        labels: tuple[str, ...] | None = ("person",),
        device: str = "cpu",
    ):
        self.weights_path = Path(weights_path)
        if not self.weights_path.is_file():
            raise FileNotFoundError(f"YOLO weights file {self.weights_path} does not exist (give a local model file)")
        os.environ.setdefault("YOLO_OFFLINE", "1")  # ultralytics: no update checks, no asset downloads
        try:
            from ultralytics import YOLO
        except ImportError as e:
            raise ImportError(
                f"YOLODetector({self.weights_path}) needs the optional package 'ultralytics', which is not "
                "installed; install it or use HOGPersonDetector"
            ) from e
        self._model = YOLO(str(self.weights_path))
        self.score_threshold = float(score_threshold)
        self.labels = None if labels is None else tuple(labels)
        self.device = device

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        """Detections in an (H, W, 3) uint8 RGB image, best first."""
        bgr = np.ascontiguousarray(np.asarray(rgb)[..., ::-1])  # ultralytics takes numpy images as BGR
        result = self._model.predict(bgr, conf=self.score_threshold, device=self.device, verbose=False)[0]
        names = result.names
        boxes = result.boxes
        out = []
        for xyxy, conf, cls in zip(boxes.xyxy.cpu().numpy(), boxes.conf.cpu().numpy(), boxes.cls.cpu().numpy()):
            label = str(names[int(cls)])
            if self.labels is None or label in self.labels:
                out.append(Detection(xyxy, float(conf), label))
        return sorted(out, key=lambda d: -d.score)
