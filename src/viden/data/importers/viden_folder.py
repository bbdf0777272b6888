"""Importer of the ViDEN authors' dataset folders, in either of their two layouts (below).

Early layout (one folder per demo)::

    traj_data.json      {gt_frame, odom_frame, relative_frame}: each {position: T x [x, y], yaw: T}
    visual_data/N.jpg   RGB frames 0..T-1, no depth
    metadata.json       topics, counts, ``sync_rate`` (Hz)

Later layout::

    visual_data/rgb/N.jpg, visual_data/depth/N.jpg   depth as 8-bit 255 * clip(mm, 0, 10000) / 10000
    traj_robot_data.json    same three frames as traj_data.json
    traj_target_data.json   T dicts: position [3] in the camera frame (x forward, y left; all zeros = none),
                            bbox2d, confidence, label
    metadata.json

The pose is ``odom_frame`` (already w.r.t. the first pose); stamps are ``i / sync_rate``. The 8-bit depth
is decoded to ``round(v * 10000 / 255)`` mm (a 39 mm quantisation step; 0 stays invalid). A folder without
depth is refused unless ``allow_missing_depth`` (zero depth at the RGB resolution, attr ``depth_missing``).
Intrinsics: the ZED Mini (90 x 60 deg) at the image resolution unless ``camera`` is given. A ``bbox2d`` of
four numbers is taken as (u_min, v_min, u_max, v_max) RGB pixels and scaled to the depth image.

:func:`import_folder` also takes GNM / ViNT trajectory folders (``traj_data.pkl`` + ``N.jpg``), read by
:mod:`viden.data.importers.gnm`, alone or beside ViDEN folders under one parent.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import cv2
import numpy as np

from viden.camera import Intrinsics
from viden.data.imagefiles import depth_from_8bit
from viden.data.importers import fields
from viden.data.importers.gnm import TRAJ_FILE as GNM_TRAJ_FILE
from viden.data.importers.gnm import read_trajectory
from viden.demofile.demo import Demo

log = logging.getLogger(__name__)

TRAJ_FILES = ("traj_robot_data.json", "traj_data.json")  # later, early layout
FOLDER_FILES = (*TRAJ_FILES, GNM_TRAJ_FILE)  # what makes a folder one demo: a ViDEN or a GNM / ViNT layout
RATE_SPAN_HZ = (0.1, 1000.0)  # a camera frame rate outside this is not one (and its stamps would over- or underflow)


class FolderImportError(ValueError):
    """A ViDEN folder cannot be imported; the message names the folder, file and what was expected."""


def demo_folders(root) -> list[Path]:
    """``root`` itself when it is one demo folder (ViDEN or GNM), else its demo sub-folders (sorted by name)."""
    root = Path(root)
    if not root.is_dir():
        raise FolderImportError(f"{root}: not a folder")
    if any((root / f).is_file() for f in FOLDER_FILES):
        return [root]
    subs = sorted(p for p in root.iterdir() if p.is_dir() and any((p / f).is_file() for f in FOLDER_FILES))
    if not subs:
        raise FolderImportError(
            f"{root}: neither a ViDEN demo folder nor a GNM trajectory folder, nor a parent of any "
            f"(no {' / '.join(FOLDER_FILES)})"
        )
    return subs


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise FolderImportError(f"{path}: cannot read JSON ({e})") from e


def _frames(folder: Path, sub: str, T: int) -> list[Path]:
    paths = [folder / "visual_data" / sub / f"{i}.jpg" for i in range(T)]
    missing = [p for p in paths if not p.is_file()]
    if missing:
        raise FolderImportError(f"{folder}: {len(missing)} of {T} frames missing, first {missing[0]}")
    return paths


def _imread(path: Path, flags: int) -> np.ndarray:
    img = cv2.imread(str(path), flags)
    if img is None:
        raise FolderImportError(f"{path}: cannot decode image")
    return img


def _stack(frames: list[np.ndarray], paths: list[Path]) -> np.ndarray:
    """Frames of one demo as one array; one of another size than the first is named."""
    odd = next((i for i, f in enumerate(frames) if f.shape != frames[0].shape), None)
    if odd is not None:
        shape, first = frames[odd].shape, frames[0].shape
        raise FolderImportError(f"{paths[odd]}: a frame of shape {shape}, expected {first} as frame 0")
    return np.stack(frames)


def read_folder(
    folder,
    camera: Intrinsics | None = None,
    allow_missing_depth: bool = False,
    rgb: bool = False,
    task: str | None = None,
    environment: str = "unknown",
    max_depth: float = 10.0,
) -> tuple[Intrinsics, Demo]:
    """Reads one ViDEN demo folder.

    Args:
        folder: the demo folder.
        camera: intrinsics of the depth images (default: ZED Mini at their resolution).
        allow_missing_depth: import an RGB-only (early layout) folder with zero depth.
        rgb: also store the RGB frames.
        task: default "target" when any frame has a target, else "explore".
        environment: the demo's environment attribute.
        max_depth: clipping range of the default intrinsics.

    Returns:
        (intrinsics, demo).
    """
    folder = Path(folder)
    traj_file = next((folder / f for f in TRAJ_FILES if (folder / f).is_file()), None)
    if traj_file is None:
        raise FolderImportError(f"{folder}: no {' or '.join(TRAJ_FILES)}")
    err = FolderImportError
    traj = fields.mapping(_read_json(traj_file), traj_file, "(the document)", err)
    odom = fields.mapping(traj.get("odom_frame"), traj_file, "odom_frame", err)
    yaw_list = fields.sequence(odom.get("yaw"), traj_file, "odom_frame.yaw", err)
    T = len(yaw_list)
    if T < 1:
        raise fields.fail(err, traj_file, "odom_frame.yaw", yaw_list, "one yaw per frame, at least one frame")
    yaw = np.array([fields.number(v, traj_file, f"odom_frame.yaw[{i}]", err) for i, v in enumerate(yaw_list)])
    positions = fields.sequence(odom.get("position"), traj_file, "odom_frame.position", err, T)
    pos = np.stack([fields.vector(p, traj_file, f"odom_frame.position[{i}]", err, 2) for i, p in enumerate(positions)])
    meta_file = folder / "metadata.json"
    meta = fields.mapping(_read_json(meta_file), meta_file, "(the document)", err) if meta_file.is_file() else {}
    rate = fields.number(meta.get("sync_rate"), meta_file, "sync_rate", err, positive=True, span=RATE_SPAN_HZ)
    demonstrator = meta.get("demonstrator", "unknown")
    if not isinstance(demonstrator, (str, int, float)) or isinstance(demonstrator, bool):
        raise fields.fail(err, meta_file, "demonstrator", demonstrator, "a name (a string)")

    later = (folder / "visual_data" / "depth").is_dir()
    rgb_paths = _frames(folder, "rgb" if (folder / "visual_data" / "rgb").is_dir() else "", T)
    rgb_size = _imread(rgb_paths[0], cv2.IMREAD_COLOR).shape[1::-1]
    if later:
        depth_paths = _frames(folder, "depth", T)
        depth = depth_from_8bit(_stack([_imread(p, cv2.IMREAD_GRAYSCALE) for p in depth_paths], depth_paths))
        size = (depth.shape[2], depth.shape[1])
    elif allow_missing_depth:
        log.warning("%s: no depth frames (early layout); importing with zero depth", folder)
        size = rgb_size
        depth = np.zeros((T, size[1], size[0]), np.uint16)
    else:
        raise FolderImportError(
            f"{folder}: no depth frames (visual_data/depth/ missing; the early layout has RGB only); "
            "pass allow_missing_depth to import it for inspection"
        )
    cam = camera or Intrinsics.zed_mini(*size, max_depth=max_depth)
    if (cam.width, cam.height) != size:
        raise FolderImportError(f"{folder}: depth frames are {size[0]}x{size[1]}, camera is {cam.width}x{cam.height}")

    target = np.full((T, 2), np.nan, np.float32)
    visible = np.zeros(T, bool)
    bbox = None
    target_file = folder / "traj_target_data.json"
    if target_file.is_file():
        records = fields.sequence(_read_json(target_file), target_file, "(the document)", err, T)
        bbox = np.full((T, 4), np.nan, np.float32)
        sx, sy = size[0] / rgb_size[0], size[1] / rgb_size[1]
        for i, r in enumerate(records):
            r = fields.mapping(r, target_file, f"[{i}]", err)
            p = fields.vector(r.get("position", [0, 0, 0]), target_file, f"[{i}].position", err, 3)
            if np.any(p != 0):
                target[i], visible[i] = p[:2], True
            b = r.get("bbox2d")
            if b is not None and len(fields.sequence(b, target_file, f"[{i}].bbox2d", err)):
                b = fields.vector(b, target_file, f"[{i}].bbox2d", err, 4)
                if np.any(b != 0):
                    bbox[i] = b * [sx, sy, sx, sy]
    rgb_frames = _stack([_imread(p, cv2.IMREAD_COLOR)[..., ::-1] for p in rgb_paths], rgb_paths) if rgb else None
    demo = Demo(
        demo_id=re.sub(r"[^A-Za-z0-9_-]", "_", folder.name) or "demo",
        depth=depth,
        pose=np.c_[pos, yaw],
        target=target,
        target_visible=visible,
        stamp=np.arange(T, dtype=np.float64) / rate,
        task=task or ("target" if visible.any() else "explore"),
        environment=environment,
        source=f"viden-folder:{folder.name}",
        rgb=rgb_frames,
        bbox=bbox,
        attrs={"depth_missing": not later, "demonstrator": str(demonstrator)},
    )
    return cam, demo


def _read(folder: Path, rate_hz: float | None, **kwargs) -> tuple[Intrinsics, Demo, float]:
    """(camera, demo, rate) of a ViDEN folder (its rate from the stamps) or a GNM trajectory (``rate_hz``)."""
    if (folder / GNM_TRAJ_FILE).is_file():
        return read_trajectory(folder, rate_hz=rate_hz, **kwargs)
    cam, demo = read_folder(folder, **kwargs)
    return cam, demo, _rate(demo)


def import_folder(
    path, out, append: bool = False, overwrite: bool = False, rate_hz: float | None = None, **kwargs
) -> int:
    """Imports a demo folder or a parent of demo folders (options of :func:`read_folder`) into ``out``.

    Demos are read and written one at a time. All must share one camera and rate. ``append`` adds them to an
    existing ``out``, ``overwrite`` replaces it; otherwise an existing ``out`` is refused. ``rate_hz`` is the
    frame rate of GNM trajectories that have no ``viden.json`` (ViDEN folders carry theirs). Returns the
    frames written.
    """
    from viden.demofile.file import DemoWriter, check_out_path

    check_out_path(out, append, overwrite)
    folders = demo_folders(path)
    cam, demo, rate = _read(folders[0], rate_hz, **kwargs)
    source = f"viden-folder:{Path(path).name}"
    with DemoWriter(out, cam, round(rate, 6), source=source, append=append, overwrite=overwrite) as writer:
        _add(writer, demo, folders[0])
        for folder in folders[1:]:
            cam, demo, rate = _read(folder, rate_hz, **kwargs)
            if cam != writer.camera or not np.isclose(rate, writer.rate_hz):
                raise FolderImportError(
                    f"{folder}: camera {cam.to_dict()} at {rate} Hz differs from the first demo's "
                    f"{writer.camera.to_dict()} at {writer.rate_hz} Hz; import them into separate files"
                )
            _add(writer, demo, folder)
    return writer.frames_written


def _add(writer, demo: Demo, folder: Path) -> None:
    """``writer.add(demo)``; a demo the writer refuses (a value no layout check above caught) names its folder."""
    from viden.demofile.file import DemoFileError

    try:
        writer.add(demo)
    except DemoFileError as e:
        raise FolderImportError(f"{folder}: its demo cannot be written: {e}") from e


def _rate(demo: Demo) -> float:
    """A demo's frame rate from its stamps (10 Hz for a single frame)."""
    return 1.0 / (demo.stamp[1] - demo.stamp[0]) if len(demo) > 1 else 10.0
