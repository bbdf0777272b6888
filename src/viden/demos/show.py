"""A picture of one demonstration: its top-down path and target track, and a strip of its depth frames.

The path is the recorded odometry (w.r.t. the demo's start pose, the only frame a demo file knows); the
target track is each detection's body-frame target s_t carried into that frame with its frame's pose, so a
static human shows as a tight cluster (its spread is the detector's noise plus the odometry's drift).
``show_demo`` writes a PNG (path + strip) or an animated GIF (path so far + the current depth frame). It
never replaces an existing picture unless told to (``overwrite``, ``viden show --force``), never writes through
a symbolic link (a link at the picture's path is refused, even with ``overwrite``), and writes a temporary
file beside the picture that is renamed over it only when the picture is whole.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from viden.demofile.demo import Demo
from viden.demofile.file import DemoFile
from viden.geometry import to_world

log = logging.getLogger(__name__)


def resolve_demo_id(f: DemoFile, demo: str) -> str:
    """A demo id of ``f`` from an id or a 0-based index; raises KeyError naming the file and the choices."""
    if demo in f.demo_ids:
        return demo
    if demo.lstrip("-").isdigit() and -len(f) <= int(demo) < len(f):
        return f.demo_ids[int(demo)]
    shown = ", ".join(f.demo_ids[:5]) + (", ..." if len(f) > 5 else "")
    raise KeyError(f"{f.path}: no demo {demo!r}; give an id ({shown}) or an index 0..{len(f) - 1}")


def target_track(demo: Demo) -> np.ndarray:
    """(T, 2) the detected target in the start frame (NaN where unseen): s_t carried by the frame's pose."""
    return to_world(np.asarray(demo.pose, dtype=np.float64), np.asarray(demo.target, dtype=np.float64))


def _draw_path(ax: plt.Axes, demo: Demo, upto: int | None = None) -> None:
    pose = demo.pose[: None if upto is None else upto + 1]
    track = target_track(demo)[: None if upto is None else upto + 1]
    ax.plot(demo.pose[:, 0], demo.pose[:, 1], color="0.85", lw=1)
    ax.plot(pose[:, 0], pose[:, 1], color="tab:blue", lw=1.5, label="camera (odometry)")
    ax.plot(*demo.pose[0, :2], "o", color="tab:green", ms=6, label="start")
    step = max(1, len(pose) // 12)
    q = pose[::step]
    ax.quiver(q[:, 0], q[:, 1], np.cos(q[:, 2]), np.sin(q[:, 2]), color="tab:blue", scale=25, width=0.004)
    seen = np.isfinite(track[:, 0])
    if seen.any():
        ax.scatter(track[seen, 0], track[seen, 1], s=6, color="tab:red", alpha=0.5, label="target s_t")
    ax.plot(*pose[-1, :2], "s", color="tab:blue", ms=5)
    pts = np.concatenate([demo.pose[:, :2], target_track(demo)[np.isfinite(demo.target[:, 0])]])
    lo, hi = pts.min(0), pts.max(0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2 + 0.5, 1.0)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=7)


def _draw_depth(ax: plt.Axes, demo: Demo, depth: np.ndarray, i: int, max_depth: float) -> None:
    ax.imshow(np.where(depth > 0, depth, np.nan), cmap="viridis_r", vmin=0.0, vmax=max_depth)
    if demo.bbox is not None and np.isfinite(demo.bbox[i]).all():
        u0, v0, u1, v1 = demo.bbox[i]
        ax.add_patch(Rectangle((u0 - 0.5, v0 - 0.5), u1 - u0, v1 - v0, fill=False, color="red", lw=1))
    ax.set_title(f"t={demo.stamp[i] - demo.stamp[0]:.1f}s", fontsize=7)
    ax.axis("off")


def _figure_png(demo: Demo, frames: np.ndarray, idx: np.ndarray, max_depth: float) -> plt.Figure:
    cols = max(1, (len(idx) + 1) // 2)
    fig = plt.figure(figsize=(6.0 + 1.8 * cols, 6.0))
    grid = fig.add_gridspec(2, 1 + cols, width_ratios=[3.3, *[1] * cols])
    _draw_path(fig.add_subplot(grid[:, 0]), demo)
    for j, i in enumerate(idx):
        _draw_depth(fig.add_subplot(grid[j // cols, 1 + j % cols]), demo, frames[j], int(i), max_depth)
    seen = 100.0 * float(np.mean(demo.target_visible))
    fig.suptitle(
        f"{demo.demo_id}: {demo.task}, {demo.environment}, {len(demo)} frames "
        f"({demo.duration_s:.1f} s), target seen {seen:.0f} %",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def _gif_frame(demo: Demo, depth: np.ndarray, i: int, max_depth: float) -> np.ndarray:
    fig, (a, b) = plt.subplots(1, 2, figsize=(8, 4), gridspec_kw={"width_ratios": [1.3, 1]})
    _draw_path(a, demo, upto=i)
    _draw_depth(b, demo, depth, i, max_depth)
    fig.tight_layout()
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return img


IMAGE_SUFFIXES = (".png", ".gif")


def check_picture_path(out: Path, overwrite: bool, what: str = "picture") -> None:
    """Raises ``ValueError`` when ``out`` is a symbolic link (always) or exists and ``overwrite`` is not given."""
    if out.is_symlink():
        raise ValueError(
            f"{out}: is a symbolic link (to {os.readlink(out)}); refused even with --force, so that nothing is "
            f"written through it: give the {what} a path of its own"
        )
    if out.exists():
        kind = "a folder" if out.is_dir() else "an existing file"
        if out.is_dir() or not overwrite:
            how = "give another path" if out.is_dir() else "pass --force to replace it, or give another --out"
            raise ValueError(f"{out}: is {kind} and would be replaced by the {what}; refused ({how})")


def show_demo(
    path: str | Path,
    demo: str,
    out: str | Path | None = None,
    n_strip: int = 8,
    gif_frames: int = 60,
    overwrite: bool = False,
) -> Path:
    """Draws one demo of a demo file as a PNG (path + depth strip) or a GIF (animated), by ``out``'s suffix.

    Args:
        path: the demo file.
        demo: a demo id or a 0-based index.
        out: the image to write; ``<file stem>_<demo id>.png`` beside the demo file by default.
        n_strip: depth frames in the PNG's strip.
        gif_frames: at most this many frames in a GIF (evenly spaced).
        overwrite: replace an existing picture at ``out`` (a symbolic link there is refused all the same).

    Returns:
        The path written.

    Raises:
        ValueError: ``out`` has another suffix, is a symbolic link, or exists without ``overwrite``; nothing is
            written then.
    """
    if out is not None and Path(out).suffix.lower() not in IMAGE_SUFFIXES:
        raise ValueError(f"{out}: cannot write {Path(out).suffix or 'no suffix'!r} images, expected {IMAGE_SUFFIXES}")
    with DemoFile(path) as f:
        demo_id = resolve_demo_id(f, str(demo))
        out = Path(out) if out is not None else Path(path).with_name(f"{Path(path).stem}_{demo_id}.png")
        check_picture_path(out, overwrite)
        d = f[demo_id]
        max_depth = f.camera.max_depth
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp{out.suffix}")
    try:
        if out.suffix.lower() == ".gif":
            import imageio.v3 as iio

            idx = np.unique(np.linspace(0, len(d) - 1, min(gif_frames, len(d))).round().astype(int))
            images = [_gif_frame(d, d.depth[i], int(i), max_depth) for i in idx]
            period_ms = 1000.0 * float(np.diff(d.stamp[idx]).mean()) if len(idx) > 1 else 100.0
            iio.imwrite(tmp, np.stack(images), extension=".gif", duration=period_ms, loop=0)
        else:
            idx = np.unique(np.linspace(0, len(d) - 1, min(n_strip, len(d))).round().astype(int))
            fig = _figure_png(d, d.depth[idx], idx, max_depth)
            fig.savefig(tmp, dpi=110, format="png")
            plt.close(fig)
        check_picture_path(out, overwrite)  # again: a link or a file may have appeared while it was drawn
        os.replace(tmp, out)  # replaces a path, never what a link there points to
    finally:
        tmp.unlink(missing_ok=True)
    log.info("wrote %s (%s of %s)", out, demo_id, path)
    return out
