"""Reader of GNM / ViNT trajectory folders (the layout visualnav-transformer trains on).

A dataset is a folder of trajectory folders; one trajectory::

    traj_data.pkl   a pickled dict: position (T, 2) float x, y and yaw (T,) (or (T, 1)) in the odometry frame
    0.jpg ... T-1.jpg
                    the camera frames, RGB in GNM / ViNT datasets
    depth/0.png ... depth/T-1.png
                    (viden) 16-bit PNG depth in millimetres, beside the colour frames
    viden.json      (viden) the sidecar: camera, rate, the demo's id, task, environment, source, attributes,
                    stamps, targets, their visibility and boxes; ``images`` says what the JPEGs hold

The layout stores no frame rate: without ``viden.json`` it must be given (``rate_hz``; GNM's processing
scripts sample at 4 Hz by default). Poses are expressed w.r.t. the first frame, with the yaw left continuous
(the first pose subtracted, not wrapped). A trajectory without a ``depth/`` folder (every GNM / ViNT dataset:
they are RGB-only) is refused unless ``allow_missing_depth`` (zero depth at the images' size, attribute
``depth_missing``). ``traj_data.pkl`` is unpickled with only numpy's array and scalar constructors allowed,
so a pickle from elsewhere cannot run code.
"""

from __future__ import annotations

import io
import json
import logging
import math
import pickle
import re
from pathlib import Path

import numpy as np

from viden.camera import Intrinsics
from viden.data.importers import fields
from viden.demofile.demo import TASKS, Demo
from viden.demofile.layout import DEMO_ATTRIBUTES
from viden.geometry import to_body

log = logging.getLogger(__name__)

TRAJ_FILE = "traj_data.pkl"
DEPTH_DIR = "depth"
SIDECAR = "viden.json"
SIDECAR_FORMAT, SIDECAR_VERSION = "viden-gnm", 1
IMAGES_RGB, IMAGES_DEPTH = "rgb", "depth"  # what the sidecar says the JPEGs hold
RESERVED_ATTRS = tuple(a.name for a in DEMO_ATTRIBUTES)  # a demo's own attributes, not extra ones

_PICKLE_GLOBALS = {  # what pickles of numpy arrays and scalars name, in numpy 1 and 2 and protocols 2 to 5
    *(
        (module, name)
        for module in ("numpy.core.multiarray", "numpy._core.multiarray")
        for name in ("_reconstruct", "scalar")
    ),
    *((module, "_frombuffer") for module in ("numpy.core.numeric", "numpy._core.numeric")),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("_codecs", "encode"),  # protocol 2 writes bytes as _codecs.encode(text, "latin1")
}


class GnmImportError(ValueError):
    """A GNM / ViNT trajectory cannot be imported; the message names the folder, file, field and value."""


class _ArrayUnpickler(pickle.Unpickler):
    """An unpickler that builds numpy arrays, dicts, lists and numbers, and refuses every other global."""

    def find_class(self, module: str, name: str):
        if (module, name) not in _PICKLE_GLOBALS:
            raise pickle.UnpicklingError(f"global {module}.{name} is not allowed (only numpy arrays are)")
        return super().find_class(module, name)


def is_trajectory(folder: Path) -> bool:
    """Whether ``folder`` is a GNM / ViNT trajectory folder."""
    return (Path(folder) / TRAJ_FILE).is_file()


def read_traj_data(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``traj_data.pkl`` -> (position (T, 2) float64, yaw (T,) float64), checked: T >= 1, finite values."""
    try:
        data = _ArrayUnpickler(io.BytesIO(path.read_bytes())).load()
    except (OSError, pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError) as e:
        raise GnmImportError(f"{path}: cannot read the pickle ({e})") from e
    except (RecursionError, MemoryError) as e:
        raise GnmImportError(f"{path}: cannot read the pickle ({type(e).__name__})") from e
    if not isinstance(data, dict) or "position" not in data or "yaw" not in data:
        found = sorted(map(str, data)) if isinstance(data, dict) else type(data).__name__
        raise GnmImportError(f"{path}: holds {found}, expected a dict with 'position' and 'yaw'")
    try:
        position = np.asarray(data["position"], dtype=np.float64)
        yaw = np.asarray(data["yaw"], dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as e:
        raise GnmImportError(f"{path}: field 'position' or 'yaw' is not numeric ({e})") from e
    if yaw.ndim == 2 and yaw.shape[1] == 1:
        yaw = yaw[:, 0]
    if yaw.ndim != 1 or len(yaw) < 1:
        raise GnmImportError(f"{path}: field 'yaw' has shape {yaw.shape}, expected (T,) with T >= 1")
    if position.shape != (len(yaw), 2):
        raise GnmImportError(f"{path}: field 'position' has shape {position.shape}, expected ({len(yaw)}, 2)")
    fields.finite_rows(position, path, "position", GnmImportError)
    fields.finite_rows(yaw[:, None], path, "yaw", GnmImportError)
    return position, yaw


def _read_sidecar(folder: Path, T: int) -> dict | None:
    """``viden.json`` of a trajectory, every field it holds checked, as plain values (None: there is none)."""
    path = folder / SIDECAR
    if not path.is_file():
        return None
    try:
        side = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise GnmImportError(f"{path}: cannot read JSON ({e})") from e
    side = fields.mapping(side, path, "(the document)", GnmImportError)
    if side.get("format") != SIDECAR_FORMAT or side.get("version") != SIDECAR_VERSION:
        raise GnmImportError(
            f"{path}: format {fields.show(side.get('format'))} version {fields.show(side.get('version'))}, "
            f"expected {SIDECAR_FORMAT!r} version {SIDECAR_VERSION}"
        )
    err = GnmImportError
    out: dict = {"stamp": fields.stamps(side.get("stamp"), path, "stamp", err, T)}
    out["target"] = fields.rows(side.get("target"), path, "target", err, T, 2)
    visible = fields.sequence(side.get("target_visible"), path, "target_visible", err, T)
    out["target_visible"] = np.array(
        [fields.flag(v, path, f"target_visible[{i}]", err) for i, v in enumerate(visible)], bool
    )
    unseen = np.flatnonzero(out["target_visible"] & np.isnan(out["target"][:, 0]))
    if unseen.size:
        i = int(unseen[0])
        raise fields.fail(err, path, f"target[{i}]", None, "a target [x, y] where target_visible is true")
    out["bbox"] = None if side.get("bbox") is None else fields.rows(side["bbox"], path, "bbox", err, T, 4)
    try:
        out["camera"] = Intrinsics.from_dict(side.get("camera"))
    except (TypeError, ValueError) as e:
        raise GnmImportError(f"{path}: field 'camera' missing or malformed ({e})") from e
    out["rate_hz"] = fields.number(side.get("rate_hz"), path, "rate_hz", err, positive=True)
    for key, check in (
        ("demo_id", fields.demo_id),
        ("environment", fields.text),
        ("source", fields.text),
    ):
        if side.get(key) is not None:
            out[key] = check(side[key], path, key, err)
    if side.get("task") is not None:
        out["task"] = fields.text(side["task"], path, "task", err, TASKS)
    if side.get("images") is not None:
        out["images"] = fields.text(side["images"], path, "images", err, (IMAGES_RGB, IMAGES_DEPTH))
    out["attrs"] = fields.attrs(side.get("attrs", {}), path, "attrs", err, RESERVED_ATTRS)
    return out


def _stack(frames: list[np.ndarray], paths: list[Path]) -> np.ndarray:
    """Frames of one trajectory as one array; one of another size than the first is named."""
    odd = next((i for i, f in enumerate(frames) if f.shape != frames[0].shape), None)
    if odd is not None:
        raise GnmImportError(
            f"{paths[odd]}: a frame of shape {frames[odd].shape}, expected {frames[0].shape} as frame 0"
        )
    return np.stack(frames)


def _frames(folder: Path, sub: str, suffix: str, T: int) -> list[Path]:
    paths = [folder / sub / f"{i}{suffix}" for i in range(T)]
    missing = [p for p in paths if not p.is_file()]
    if missing:
        raise GnmImportError(f"{folder}: {len(missing)} of {T} frames missing, first {missing[0]}")
    return paths


def read_trajectory(
    folder,
    camera: Intrinsics | None = None,
    allow_missing_depth: bool = False,
    rgb: bool = False,
    task: str | None = None,
    environment: str = "unknown",
    max_depth: float = 10.0,
    rate_hz: float | None = None,
) -> tuple[Intrinsics, Demo, float]:
    """Reads one GNM / ViNT trajectory folder.

    Args:
        folder: the trajectory folder (holding ``traj_data.pkl``).
        camera: intrinsics of the depth images (default: the sidecar's, else the ZED Mini at their size).
        allow_missing_depth: import a trajectory without ``depth/`` with zero depth.
        rgb: also store the JPEG frames as colour (unless the sidecar says they are pictures of depth).
        task: default: the sidecar's, else "target" when any frame has a target, else "explore".
        environment: the demo's environment attribute when the sidecar gives none.
        max_depth: clipping range of the default intrinsics.
        rate_hz: the frame rate when there is no sidecar (the layout stores none).

    Returns:
        (intrinsics, demo, frame rate in Hz).
    """
    from viden.data.imagefiles import ImageFileError, read_depth_png, read_rgb

    folder = Path(folder)
    position, yaw = read_traj_data(folder / TRAJ_FILE)
    T = len(yaw)
    side = _read_sidecar(folder, T)
    rate = float(side["rate_hz"]) if side else rate_hz
    if rate is None or not 0 < rate < math.inf:
        raise GnmImportError(
            f"{folder}: frame rate {rate!r}: the GNM layout stores none and there is no {SIDECAR}; "
            "give the rate the trajectory was sampled at (--rate; GNM's scripts default to 4 Hz)"
        )
    jpgs = _frames(folder, "", ".jpg", T)
    has_depth = (folder / DEPTH_DIR).is_dir()
    try:
        if has_depth:
            depth_paths = _frames(folder, DEPTH_DIR, ".png", T)
            depth = _stack([read_depth_png(p) for p in depth_paths], depth_paths)
        elif allow_missing_depth:
            log.warning("%s: no depth frames (no %s/ folder); importing with zero depth", folder, DEPTH_DIR)
            h, w = read_rgb(jpgs[0]).shape[:2]
            depth = np.zeros((T, h, w), np.uint16)
        else:
            raise GnmImportError(
                f"{folder}: no depth frames: no {DEPTH_DIR}/ folder of 16-bit millimetre PNGs (0.png ...) beside "
                "the images (GNM / ViNT datasets are RGB-only); add one, or pass --allow-missing-depth "
                "(allow_missing_depth) to import it with zero depth"
            )
        colour = rgb and (side or {}).get("images", IMAGES_RGB) == IMAGES_RGB
        frames = _stack([read_rgb(p) for p in jpgs], jpgs) if colour else None
    except ImageFileError as e:
        raise GnmImportError(str(e)) from e
    size = (depth.shape[2], depth.shape[1])
    cam = camera or (side["camera"] if side else Intrinsics.zed_mini(*size, max_depth=max_depth))
    if (cam.width, cam.height) != size:
        raise GnmImportError(f"{folder}: depth frames are {size[0]}x{size[1]}, camera is {cam.width}x{cam.height}")

    pose = np.c_[position, yaw]
    if np.any(pose[0] != 0):  # odometry w.r.t. the first pose; the yaw stays continuous
        pose = np.c_[to_body(pose[0], position), yaw - yaw[0]]
    if side:
        stamp, target, visible, bbox = side["stamp"], side["target"], side["target_visible"], side["bbox"]
    else:
        stamp = np.arange(T, dtype=np.float64) / rate
        target, visible, bbox = np.full((T, 2), np.nan, np.float32), np.zeros(T, bool), None
    meta = side or {}
    attrs = dict(meta.get("attrs", {}))
    if not side or not has_depth:
        attrs["depth_missing"] = not has_depth
    demo = Demo(
        demo_id=meta.get("demo_id") or re.sub(r"[^A-Za-z0-9_-]", "_", folder.name) or "demo",
        depth=depth,
        pose=pose,
        target=target,
        target_visible=visible,
        stamp=stamp,
        task=task or meta.get("task") or ("target" if visible.any() else "explore"),
        environment=meta.get("environment", environment),
        source=meta.get("source", f"gnm:{folder.name}"),
        rgb=frames,
        bbox=bbox,
        attrs=attrs,
    )
    return cam, demo, rate
