"""Videos of rollouts and replays: frames side by side, written as MP4 (H.264 through imageio-ffmpeg) or GIF.

MP4 is the default everywhere a video is written (``eval.py video=``, ``deploy.py replay video=``): a 40 s
rollout is a few hundred kB instead of several MB, and any player seeks in it. GIF stays for pages and chats
that only show images. H.264 in yuv420p needs even sides, and ffmpeg rescales frames whose sides are not
multiples of its 16-pixel macro blocks, so :func:`write_video` pads every frame with white to a multiple of 16
instead (nothing is resampled). The ffmpeg executable comes with the imageio-ffmpeg wheel.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

VIDEO_FORMATS = ("mp4", "gif")
BLOCK = 16  # pixels: H.264 macro block


def side_by_side(left: np.ndarray, right: np.ndarray, gap: int = 4) -> np.ndarray:
    """``left`` scaled (nearest) to the height of ``right``, a white gap, then ``right``: (h, w, 3) uint8."""
    h = right.shape[0]
    if left.shape[0] != h:
        rows = (np.arange(h) * left.shape[0] / h).astype(int)
        cols = (np.arange(round(left.shape[1] * h / left.shape[0])) * left.shape[0] / h).astype(int)
        left = left[rows][:, cols]
    return np.concatenate([left, np.full((h, gap, 3), 255, np.uint8), right], axis=1)


def video_format(path: str | Path) -> str:
    """The format of a video file by its suffix ("mp4" or "gif"); raises ValueError naming the file otherwise."""
    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"{path}: cannot write {fmt or 'no suffix'!r} videos, expected one of {VIDEO_FORMATS}")
    return fmt


def _padded(frame: np.ndarray, height: int, width: int) -> np.ndarray:
    out = np.full((height, width, 3), 255, np.uint8)
    out[: frame.shape[0], : frame.shape[1]] = frame[..., :3]
    return out


def write_video(path: str | Path, frames: Sequence[np.ndarray], fps: float = 10.0) -> Path:
    """Writes (h, w, 3) uint8 RGB frames as an MP4 (H.264) or a GIF, by the suffix of ``path``.

    Frames of different sizes are padded to the largest (MP4: up to a multiple of 16 pixels) with white.

    Returns:
        ``path``.
    """
    path = Path(path)
    fmt = video_format(path)
    if not len(frames):
        raise ValueError(f"{path}: no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    h = max(f.shape[0] for f in frames)
    w = max(f.shape[1] for f in frames)
    if fmt == "gif":
        import imageio.v3 as iio

        iio.imwrite(path, np.stack([_padded(f, h, w) for f in frames]), extension=".gif", duration=1000.0 / fps, loop=0)
        return path
    import imageio_ffmpeg

    h, w = -(-h // BLOCK) * BLOCK, -(-w // BLOCK) * BLOCK
    writer = imageio_ffmpeg.write_frames(str(path), (w, h), fps=fps, codec="libx264", macro_block_size=BLOCK)
    writer.send(None)  # start ffmpeg
    try:
        for f in frames:
            writer.send(np.ascontiguousarray(_padded(f, h, w)))
    finally:
        writer.close()
    return path


def count_frames(path: str | Path) -> int:
    """The number of frames of an MP4 or GIF file (MP4: ffmpeg decodes it, ``imageio_ffmpeg.count_frames_and_secs``)."""
    if video_format(path) == "gif":
        import imageio.v3 as iio

        return int(iio.improps(path, index=None).shape[0])
    import imageio_ffmpeg

    return int(imageio_ffmpeg.count_frames_and_secs(str(path))[0])
