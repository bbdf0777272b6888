"""Export of a demo file as GNM / ViNT trajectory folders (the layout of :mod:`viden.data.importers.gnm`).

Each demo becomes ``<out>/<demo_id>/`` with ``traj_data.pkl`` (``position`` (T, 2) and ``yaw`` (T,), float64:
the demo's poses exactly), the numbered frames ``0.jpg ... T-1.jpg`` that GNM / ViNT train on, the exact depth
as 16-bit millimetre PNGs in ``depth/`` beside them, and the sidecar ``viden.json`` with what the layout has no
field for (camera, rate, the demo's id, task, environment, source and attributes, stamps, targets, their
visibility and boxes).

The JPEGs are the demo's colour frames where it has them; a depth-only demo's JPEGs are pictures of its depth
(:func:`viden.data.imagefiles.depth_to_8bit` in all three channels, far is bright), so that an RGB-based GNM
consumer runs and sees depth as a grey image; the sidecar records which (``images``).
"""

from __future__ import annotations

import json
import logging
import math
import pickle
from pathlib import Path

import numpy as np

from viden.data.exporters.output import check_out_folder, folder_output
from viden.data.importers.gnm import (
    DEPTH_DIR,
    IMAGES_DEPTH,
    IMAGES_RGB,
    SIDECAR,
    SIDECAR_FORMAT,
    SIDECAR_VERSION,
    TRAJ_FILE,
    is_trajectory,
)
from viden.demofile.demo import Demo

log = logging.getLogger(__name__)


def is_gnm_dataset(folder: Path) -> bool:
    """Whether ``folder`` holds only GNM trajectory folders (the only kind of folder an export replaces)."""
    return all(p.is_dir() and is_trajectory(p) for p in Path(folder).iterdir())


def _rows(a: np.ndarray | None) -> list | None:
    """(T, n) floats -> JSON rows, null where a row has a NaN."""
    if a is None:
        return None
    return [None if not np.isfinite(r).all() else [float(v) for v in r] for r in np.asarray(a, np.float64)]


def write_trajectory(folder: Path, demo: Demo, camera, rate_hz: float) -> None:
    """Writes one demo as a GNM trajectory folder (``folder`` exists and is empty)."""
    from viden.data.imagefiles import depth_to_8bit, write_image
    from viden.demofile.file import depth_to_mm

    pose = np.asarray(demo.pose, np.float64)
    with open(folder / TRAJ_FILE, "wb") as fh:
        pickle.dump({"position": pose[:, :2].copy(), "yaw": pose[:, 2].copy()}, fh, protocol=4)
    mm = depth_to_mm(demo.depth, camera.max_depth)
    (folder / DEPTH_DIR).mkdir()
    for i, frame in enumerate(mm):
        write_image(folder / DEPTH_DIR / f"{i}.png", frame)
        picture = demo.rgb[i] if demo.rgb is not None else np.repeat(depth_to_8bit(frame)[..., None], 3, axis=2)
        write_image(folder / f"{i}.jpg", picture)
    sidecar = {
        "format": SIDECAR_FORMAT,
        "version": SIDECAR_VERSION,
        "demo_id": demo.demo_id,
        "task": demo.task,
        "environment": demo.environment,
        "source": demo.source,
        "attrs": {k: v.item() if isinstance(v, np.generic) else v for k, v in demo.attrs.items()},
        "rate_hz": rate_hz,
        "camera": camera.to_dict(),
        "images": IMAGES_RGB if demo.rgb is not None else IMAGES_DEPTH,
        "stamp": [float(t) for t in np.asarray(demo.stamp, np.float64)],
        "target": _rows(demo.target),
        "target_visible": [bool(v) for v in demo.target_visible],
        "bbox": _rows(demo.bbox),
    }
    (folder / SIDECAR).write_text(json.dumps(sidecar) + "\n")


def export_gnm(path, out, overwrite: bool = False) -> tuple[int, int, float]:
    """Writes the demo file ``path`` as GNM / ViNT trajectory folders in ``out``.

    ``out`` must not exist, or be empty, or (with ``overwrite``) hold only GNM trajectory folders, which are
    replaced; the folder appears only when every demo was written. Demos are read one at a time.

    Returns:
        (trajectories, frames, the mean distance between consecutive frames in metres: what ViNT's data
        config calls ``metric_waypoint_spacing``).
    """
    from viden.demofile.file import DemoFile

    out = check_out_folder(out, overwrite, "GNM", is_gnm_dataset, source=path)
    frames, steps, distance = 0, 0, 0.0
    with DemoFile(path) as f, folder_output(out) as tmp:
        for did in f.demo_ids:
            demo = f[did]
            (tmp / did).mkdir()
            write_trajectory(tmp / did, demo, f.camera, f.rate_hz)
            frames += len(demo)
            steps += len(demo) - 1
            distance += float(np.linalg.norm(np.diff(demo.pose[:, :2], axis=0), axis=1).sum())
        n = len(f.demo_ids)
    spacing = distance / steps if steps else math.nan
    log.info("%s: %d trajectories, %d frames, %.3f m between frames", out, n, frames, spacing)
    return n, frames, spacing
