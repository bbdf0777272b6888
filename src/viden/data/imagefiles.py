"""Frames as image files, for the formats that keep depth and colour as pictures (importers and exporters).

Depth is written as a single-channel 16-bit PNG of millimetres (0 = no measurement), the demo file's own
unit, so that it survives a round trip bit-exactly; any PNG reader gives the millimetres back (Pillow opens
it in mode ``I;16``). Where a format wants an 8-bit picture, depth is ``round(255 * clip(mm, 0, 10000) /
10000)``, the encoding of the ViDEN authors' later folder layout (a 39 mm step; only for looking at, never
read back as depth). Colour frames are RGB in memory; OpenCV's BGR order stays inside this module.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

DEPTH_8BIT_MAX_MM = 10000.0


class ImageFileError(ValueError):
    """An image file or buffer cannot be decoded as the frame expected; the message names it."""


def encode_png(image: np.ndarray) -> bytes:
    """(H, W) uint16 millimetres or (H, W, 3) uint8 RGB -> PNG bytes (lossless)."""
    data = image[..., ::-1] if image.ndim == 3 else image
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(data))
    if not ok:
        raise ImageFileError(f"cannot encode a {image.dtype} {image.shape} frame as PNG")
    return buf.tobytes()


def decode_depth_png(data: bytes, where: str) -> np.ndarray:
    """16-bit single-channel PNG bytes -> (H, W) uint16 millimetres; ``where`` names the source in errors."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageFileError(f"{where}: cannot decode the image")
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    if img.dtype != np.uint16 or img.ndim != 2:
        raise ImageFileError(
            f"{where}: a {img.dtype} image of shape {img.shape}, expected a single-channel 16-bit PNG of millimetres"
        )
    return img


def decode_rgb(data: bytes, where: str) -> np.ndarray:
    """PNG or JPEG bytes -> (H, W, 3) uint8 RGB."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ImageFileError(f"{where}: cannot decode the image")
    return img[..., ::-1].copy()


def _read_bytes(path: Path) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as e:
        raise ImageFileError(f"{path}: cannot read ({e})") from e


def read_depth_png(path: Path) -> np.ndarray:
    """A 16-bit millimetre PNG file -> (H, W) uint16."""
    return decode_depth_png(_read_bytes(path), str(path))


def read_rgb(path: Path) -> np.ndarray:
    """A PNG or JPEG file -> (H, W, 3) uint8 RGB."""
    return decode_rgb(_read_bytes(path), str(path))


def write_image(path: Path, image: np.ndarray) -> None:
    """Writes (H, W) uint16 mm or (H, W[, 3]) uint8 (RGB) to ``path``; the suffix picks the codec."""
    data = image[..., ::-1] if image.ndim == 3 else image
    if not cv2.imwrite(str(path), np.ascontiguousarray(data)):
        raise ImageFileError(f"{path}: cannot write a {image.dtype} {image.shape} image")


def depth_to_8bit(mm: np.ndarray) -> np.ndarray:
    """(..., H, W) uint16 mm -> uint8 ``round(255 * clip(mm, 0, 10000) / 10000)`` (a picture, not data)."""
    v = np.rint(255.0 * np.clip(mm.astype(np.float64), 0.0, DEPTH_8BIT_MAX_MM) / DEPTH_8BIT_MAX_MM)
    return v.astype(np.uint8)


def depth_from_8bit(v: np.ndarray) -> np.ndarray:
    """The inverse of :func:`depth_to_8bit` up to its step: uint8 -> uint16 ``round(v * 10000 / 255)`` mm."""
    return np.rint(v.astype(np.float64) * (DEPTH_8BIT_MAX_MM / 255.0)).astype(np.uint16)
