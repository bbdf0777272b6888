"""Reader of LeRobotDataset v3.0 folders in the layout ``viden export --format lerobot`` writes.

The layout (``codebase_version`` "v3.0"; docs/formats.md#lerobotdataset-v30 shows it as a table)::

    meta/info.json                    codebase_version, fps, features {key: {dtype, shape, names[, info]}},
                                      total_episodes, total_frames, total_tasks, chunks_size, data_path, ...
    meta/stats.json                   per feature: min, max, mean, std, count
    meta/tasks.parquet                task (the index) -> task_index
    meta/episodes/chunk-000/file-000.parquet
                                      one row per episode: episode_index, tasks, length, data/chunk_index,
                                      data/file_index, dataset_from_index, dataset_to_index, stats/<key>/<stat>
    data/chunk-000/file-000.parquet   one row per frame, many episodes per file (``data_path``)
    meta/viden.json                   viden's sidecar: camera, rate and each episode's demo id, task, attributes

Frame columns: ``observation.images.depth`` (an image feature: ``{bytes, path}``, a 16-bit PNG of
millimetres, ``info.is_depth_map``), ``observation.state`` (x, y, yaw float32), ``observation.target``
(x, y float32, (0, 0) where unseen) with ``observation.target_visible`` (bool), optional ``observation.bbox``
(4 float32, zeros where none) and ``observation.images.rgb`` (PNG), the exact ``viden.pose`` (float64) and
``viden.stamp`` (float64 seconds), LeRobot's ``action`` (the step to the next frame, not read back), and the
index columns ``timestamp``, ``frame_index``, ``episode_index``, ``index``, ``task_index``.

Without ``viden.pose`` / ``viden.stamp`` the pose comes from ``observation.state`` (then expressed w.r.t. the
episode's first pose) and the stamps from ``timestamp``; without the sidecar the camera is the ZED Mini at
the depth resolution, the rate is ``fps``, demos are named ``episode_<index>`` and the task is read from the
task text. Every check names the file, the episode or frame, the field and the value found.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from viden.camera import MAX_IMAGE_SIDE, Intrinsics
from viden.data.importers import fields
from viden.demofile.demo import TASKS, Demo
from viden.demofile.file import MAX_DEMO_FRAMES
from viden.demofile.layout import DEMO_ATTRIBUTES
from viden.geometry import to_body

log = logging.getLogger(__name__)

CODEBASE_VERSION = "v3.0"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
EPISODES_PATH = EPISODES_DIR + "/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
SIDECAR_PATH = "meta/viden.json"
SIDECAR_FORMAT, SIDECAR_VERSION = "viden-lerobot", 1

DEPTH = "observation.images.depth"
RGB = "observation.images.rgb"
STATE = "observation.state"
ACTION = "action"
TARGET = "observation.target"
VISIBLE = "observation.target_visible"
BBOX = "observation.bbox"
POSE = "viden.pose"
STAMP = "viden.stamp"
INDEX_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
TASK_TEXT = {"target": "walk to the person", "explore": "explore; there is no person to reach"}
EPISODE_COLUMNS = ("episode_index", "tasks", "length", "data/chunk_index", "data/file_index")
RESERVED_ATTRS = tuple(a.name for a in DEMO_ATTRIBUTES)  # a demo's own attributes, not extra ones


class LeRobotImportError(ValueError):
    """A LeRobot dataset cannot be imported; the message names the file, field, value and what was expected."""


@dataclass(frozen=True)
class Episode:
    """One row of ``meta/episodes``: where an episode's frames are.

    Attributes:
        index: episode_index.
        length: number of frames.
        task: its first task text ("" when none).
        data_file: the data parquet file that holds its frames.
    """

    index: int
    length: int
    task: str
    data_file: Path


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError as e:
        raise LeRobotImportError(f"{path}: missing") from e
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise LeRobotImportError(f"{path}: cannot read JSON ({e})") from e
    if not isinstance(data, dict):
        raise LeRobotImportError(f"{path}: holds a {type(data).__name__}, expected a JSON object")
    return data


def read_info(root) -> dict:
    """Reads and checks ``meta/info.json`` of the dataset folder ``root``; returns it."""
    root = Path(root)
    path = root / INFO_PATH
    if not root.is_dir():
        raise LeRobotImportError(f"{root}: not a folder, expected a LeRobotDataset {CODEBASE_VERSION} folder")
    if not path.is_file():
        raise LeRobotImportError(
            f"{root}: no {INFO_PATH}, expected a LeRobotDataset {CODEBASE_VERSION} folder "
            f"({INFO_PATH}, {EPISODES_DIR}/, data/)"
        )
    info = _read_json(path)
    version = info.get("codebase_version")
    if version != CODEBASE_VERSION:
        raise LeRobotImportError(
            f"{path}: codebase_version = {version!r}, expected {CODEBASE_VERSION!r} "
            "(convert an older dataset with LeRobot's own converter first)"
        )
    fps = info.get("fps")
    if not isinstance(fps, (int, float)) or isinstance(fps, bool) or not 0 < fps < math.inf:
        raise LeRobotImportError(f"{path}: fps = {fps!r}, expected a positive number")
    features = info.get("features")
    if not isinstance(features, dict):
        raise LeRobotImportError(f"{path}: features = {features!r}, expected an object of feature specs")
    for key in (DEPTH, STATE):
        if key not in features:
            raise LeRobotImportError(f"{path}: features has no {key!r} (found {sorted(features)}), expected one")
    _check_feature(path, features, DEPTH, "image", 3, last=1)
    _check_feature(path, features, STATE, "float32", 1, last=3)
    for i, size in enumerate(features[DEPTH]["shape"][:2]):
        fields.whole(size, path, f"features.{DEPTH}.shape[{i}]", LeRobotImportError, 1, MAX_IMAGE_SIDE)
    names = features[STATE].get("names")
    if names is not None and names != ["x", "y", "yaw"]:
        raise LeRobotImportError(
            f"{path}: features.{STATE}.names = {fields.show(names)}, expected ['x', 'y', 'yaw'] (a pose)"
        )
    depth_info = features[DEPTH].get("info") or {}
    fields.mapping(depth_info, path, f"features.{DEPTH}.info", LeRobotImportError)
    unit = depth_info.get("depth_unit", "mm")
    if unit != "mm":
        raise LeRobotImportError(f"{path}: features.{DEPTH}.info.depth_unit = {fields.show(unit)}, expected 'mm'")
    template = info.get("data_path", DATA_PATH)
    try:
        ok = isinstance(template, str) and "{chunk_index" in template and "{file_index" in template
        ok = ok and bool(template.format(chunk_index=0, file_index=0))
    except (KeyError, IndexError, ValueError, TypeError, AttributeError):
        ok = False
    if not ok:
        raise LeRobotImportError(
            f"{path}: data_path = {fields.show(template)}, expected a template with {{chunk_index}} and {{file_index}}"
        )
    for key in ("total_episodes", "total_frames"):
        fields.whole(info.get(key), path, key, LeRobotImportError)
    return info


def _check_feature(path: Path, features: dict, key: str, dtype: str, ndim: int, last: int) -> None:
    spec = features[key]
    shape = spec.get("shape") if isinstance(spec, dict) else None
    if not isinstance(spec, dict) or spec.get("dtype") != dtype:
        raise LeRobotImportError(f"{path}: features.{key} = {spec!r}, expected dtype {dtype!r}")
    if not isinstance(shape, list) or len(shape) != ndim or shape[-1] != last:
        raise LeRobotImportError(
            f"{path}: features.{key}.shape = {shape!r}, expected {ndim} sizes ending in {last}"
            + (" ([height, width, 1]: one depth channel)" if key == DEPTH else "")
        )


def read_episodes(root: Path, info: dict) -> list[Episode]:
    """The rows of ``meta/episodes/*/*.parquet``, sorted by episode_index, checked against ``info``."""
    files = sorted((root / EPISODES_DIR).glob("*/*.parquet"))
    if not files:
        raise LeRobotImportError(f"{root / EPISODES_DIR}: no episode files (chunk-*/file-*.parquet)")
    rows = []
    template = info.get("data_path", DATA_PATH)
    err = LeRobotImportError
    for path in files:
        table = _read_parquet(path)
        missing = [c for c in EPISODE_COLUMNS if c not in table.column_names]
        if missing:
            raise LeRobotImportError(f"{path}: columns {missing} missing, expected {list(EPISODE_COLUMNS)}")
        for i, r in enumerate(table.select(list(EPISODE_COLUMNS)).to_pylist()):
            at = f"row {i}"
            index = fields.whole(r["episode_index"], path, f"{at}, episode_index", err)
            length = fields.whole(r["length"], path, f"{at}, length", err, 1, MAX_DEMO_FRAMES)
            tasks = r["tasks"] if r["tasks"] is not None else []
            tasks = fields.sequence(tasks, path, f"{at}, tasks", err)
            task = fields.text(tasks[0], path, f"{at}, tasks[0]", err) if tasks else ""
            chunk = fields.whole(r["data/chunk_index"], path, f"{at}, data/chunk_index", err)
            file = fields.whole(r["data/file_index"], path, f"{at}, data/file_index", err)
            rows.append(Episode(index, length, task, root / template.format(chunk_index=chunk, file_index=file)))
    rows.sort(key=lambda e: e.index)
    indices = [e.index for e in rows]
    if indices != list(range(len(rows))):
        raise LeRobotImportError(
            f"{root / EPISODES_DIR}: episode_index {indices[:10]}..., expected 0 .. {len(rows) - 1} each once"
        )
    for key, found in (("total_episodes", len(rows)), ("total_frames", sum(e.length for e in rows))):
        if info.get(key) != found:
            raise LeRobotImportError(
                f"{root / INFO_PATH}: {key} = {info.get(key)!r}, expected {found} (as in {EPISODES_DIR})"
            )
    return rows


def _read_parquet(path: Path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path)
    except FileNotFoundError as e:
        raise LeRobotImportError(f"{path}: missing (named by {EPISODES_DIR})") from e
    except (OSError, pa.ArrowException) as e:
        raise LeRobotImportError(f"{path}: not a readable parquet file ({e})") from e


def read_sidecar(root: Path) -> dict | None:
    """viden's ``meta/viden.json`` when the dataset has one (checked), else None."""
    path = root / SIDECAR_PATH
    if not path.is_file():
        return None
    side = _read_json(path)
    if side.get("format") != SIDECAR_FORMAT or side.get("version") != SIDECAR_VERSION:
        raise LeRobotImportError(
            f"{path}: format {side.get('format')!r} version {side.get('version')!r}, "
            f"expected {SIDECAR_FORMAT!r} version {SIDECAR_VERSION}"
        )
    err = LeRobotImportError
    try:
        camera = Intrinsics.from_dict(side.get("camera"))
    except (TypeError, ValueError) as e:
        raise LeRobotImportError(f"{path}: field 'camera' missing or malformed ({e})") from e
    rate = fields.number(side.get("rate_hz"), path, "rate_hz", err, positive=True)
    episodes = {}
    for i, e in enumerate(fields.sequence(side.get("episodes"), path, "episodes", err)):
        e = fields.mapping(e, path, f"episodes[{i}]", err)
        record = {"episode_index": fields.whole(e.get("episode_index"), path, f"episodes[{i}].episode_index", err)}
        for key, check in (("demo_id", fields.demo_id), ("environment", fields.text), ("source", fields.text)):
            if e.get(key) is not None:
                record[key] = check(e[key], path, f"episodes[{i}].{key}", err)
        if e.get("task") is not None:
            record["task"] = fields.text(e["task"], path, f"episodes[{i}].task", err, TASKS)
        if e.get("has_bbox") is not None:
            record["has_bbox"] = fields.flag(e["has_bbox"], path, f"episodes[{i}].has_bbox", err)
        record["attrs"] = fields.attrs(e.get("attrs", {}), path, f"episodes[{i}].attrs", err, RESERVED_ATTRS)
        episodes[record["episode_index"]] = record
    return {**side, "camera": camera, "rate_hz": rate, "episodes": episodes}


def _vectors(table, key: str, width: int, where: str, dtype) -> np.ndarray:
    """A column of ``table`` as an (N, width) array: a list column of ``width`` numbers per row, or (width 1) a
    scalar column; nulls, other types and rows of another length are refused, naming the field."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if key not in table.column_names:
        raise LeRobotImportError(f"{where}: no column {key!r}, expected one ({width} value(s) per frame)")
    col = table.column(key).combine_chunks()
    values = col
    if pa.types.is_list(col.type) or pa.types.is_fixed_size_list(col.type) or pa.types.is_large_list(col.type):
        lengths = pc.list_value_length(col).to_numpy(zero_copy_only=False)
        if col.null_count or (len(lengths) and not (lengths == width).all()):
            bad = int(np.flatnonzero(~(lengths == width))[0]) if len(lengths) else 0
            raise LeRobotImportError(
                f"{where}, frame {bad}, field {key!r}: {col[bad].as_py()!r}, expected {width} values per frame"
            )
        values = col.flatten()
    elif width != 1:
        raise LeRobotImportError(
            f"{where}, field {key!r}: type {col.type}, expected a list of {width} values per frame"
        )
    numeric = pa.types.is_integer(values.type) or pa.types.is_floating(values.type) or pa.types.is_boolean(values.type)
    if not numeric:
        raise LeRobotImportError(f"{where}, field {key!r}: type {col.type}, expected numbers")
    if values.null_count:
        raise LeRobotImportError(f"{where}, field {key!r}: {values.null_count} null values, expected numbers")
    flat = values.to_numpy(zero_copy_only=False)
    if flat.size != len(table) * width:
        raise LeRobotImportError(
            f"{where}, field {key!r}: {flat.size} values for {len(table)} frames, expected {width} per frame"
        )
    if (
        np.issubdtype(dtype, np.integer)
        and flat.dtype.kind == "f"
        and not (np.isfinite(flat) & (flat == np.round(flat))).all()
    ):
        raise LeRobotImportError(f"{where}, field {key!r}: values that are not whole numbers, expected indices")
    return flat.astype(dtype).reshape(len(table), width)


def _images(table, key: str, where: str, decode) -> list[np.ndarray]:
    import pyarrow as pa

    from viden.data.imagefiles import ImageFileError

    col = table.column(key).combine_chunks()
    if not pa.types.is_struct(col.type) or col.type.get_field_index("bytes") < 0:
        raise LeRobotImportError(f"{where}, field {key!r}: type {col.type}, expected an image {{bytes, path}}")
    data = col.field("bytes")
    if not (pa.types.is_binary(data.type) or pa.types.is_large_binary(data.type)):
        raise LeRobotImportError(f"{where}, field {key!r}.bytes: type {data.type}, expected PNG bytes")
    out = []
    for i, b in enumerate(data.to_pylist()):
        if b is None:
            raise LeRobotImportError(f"{where}, frame {i}, field {key!r}: no image bytes (only a path), expected PNG")
        try:
            out.append(decode(b, f"{where}, frame {i}, field {key!r}"))
        except ImageFileError as e:
            raise LeRobotImportError(str(e)) from e
    return out


def _episode_demo(table, ep: Episode, info: dict, side: dict | None, rgb: bool, source: str) -> Demo:
    """The frames of episode ``ep`` (rows of ``table``) as a Demo; ``source`` is its source without a sidecar."""
    from viden.data.imagefiles import decode_depth_png, decode_rgb

    where = f"{ep.data_file}: episode {ep.index}"
    T = len(table)
    if ep.length != T:
        raise LeRobotImportError(f"{where}: {T} frames, but {EPISODES_DIR} gives length {ep.length}")
    frame_index = _vectors(table, "frame_index", 1, where, np.int64)[:, 0]
    if not np.array_equal(frame_index, np.arange(T)):
        raise LeRobotImportError(f"{where}, field 'frame_index': {frame_index[:5].tolist()}..., expected 0 .. {T - 1}")
    shape = tuple(info["features"][DEPTH]["shape"][:2])
    if DEPTH not in table.column_names:
        raise LeRobotImportError(f"{where}: no column {DEPTH!r}, expected the depth frames")
    frames_of = _images(table, DEPTH, where, decode_depth_png)
    odd = next((i for i, f in enumerate(frames_of) if f.shape != shape), None)
    if odd is not None:
        raise LeRobotImportError(
            f"{where}, field {DEPTH!r}: frames of {frames_of[odd].shape[0]}x{frames_of[odd].shape[1]} pixels "
            f"(height x width), expected {shape[0]}x{shape[1]} from {INFO_PATH} features.{DEPTH}.shape (frame {odd})"
        )
    depth = np.stack(frames_of)
    if depth.shape[1:] != shape:
        raise LeRobotImportError(
            f"{where}, field {DEPTH!r}: frames of {depth.shape[1]}x{depth.shape[2]} pixels (height x width), "
            f"expected {shape[0]}x{shape[1]} from {INFO_PATH} features.{DEPTH}.shape"
        )
    names = table.column_names
    if POSE in names:
        pose = _vectors(table, POSE, 3, where, np.float64)
    else:
        pose = _vectors(table, STATE, 3, where, np.float64)
        if np.any(pose[0] != 0):  # odometry of some frame: w.r.t. the first pose, yaw left continuous
            pose = np.c_[to_body(pose[0], pose[:, :2]), pose[:, 2] - pose[0, 2]]
    if STAMP in names:
        stamp = _vectors(table, STAMP, 1, where, np.float64)[:, 0]
    else:
        stamp = _vectors(table, "timestamp", 1, where, np.float64)[:, 0]
    fields.finite_rows(pose, where, POSE if POSE in names else STATE, LeRobotImportError)
    fields.increasing(stamp, where, STAMP if STAMP in names else "timestamp", LeRobotImportError)
    target = np.full((T, 2), np.nan, np.float32)
    visible = np.zeros(T, bool)
    if TARGET in names and VISIBLE in names:
        visible = _vectors(table, VISIBLE, 1, where, bool)[:, 0]
        target[visible] = _vectors(table, TARGET, 2, where, np.float32)[visible]
    record = (side or {}).get("episodes", {}).get(ep.index, {})
    bbox = None
    if BBOX in names and record.get("has_bbox", True):
        bbox = _vectors(table, BBOX, 4, where, np.float32)
        bbox[(bbox == 0).all(axis=1)] = np.nan
    colour = _images(table, RGB, where, decode_rgb) if rgb and RGB in names else None
    if colour is not None and any(f.shape != colour[0].shape for f in colour):
        raise LeRobotImportError(f"{where}, field {RGB!r}: frames of different sizes, expected one size")
    frames = np.stack(colour) if colour is not None else None
    inverse = {text: task for task, text in TASK_TEXT.items()}
    task = record.get("task") or inverse.get(ep.task) or ("target" if visible.any() else "explore")
    if task not in TASKS:
        raise LeRobotImportError(f"{ep.data_file}: episode {ep.index}, field 'task': {task!r}, expected {TASKS}")
    return Demo(
        demo_id=str(record.get("demo_id", f"episode_{ep.index:06d}")),
        depth=depth,
        pose=pose,
        target=target,
        target_visible=visible,
        stamp=stamp,
        task=task,
        environment=str(record.get("environment", "unknown")),
        source=str(record.get("source", source)),
        rgb=frames,
        bbox=bbox,
        attrs=dict(record.get("attrs") or {}),
    )


def read_lerobot(root, rgb: bool = False) -> tuple[Intrinsics, float, Iterator[Demo]]:
    """Opens a LeRobotDataset v3.0 folder: (the depth camera, the frame rate in Hz, its episodes as Demos).

    The metadata is checked first; the demos are read one data file at a time as the iterator is consumed.

    Args:
        root: the dataset folder (holding ``meta/`` and ``data/``).
        rgb: also read the ``observation.images.rgb`` frames, when the dataset has them.
    """
    root = Path(root)
    info = read_info(root)
    episodes = read_episodes(root, info)
    side = read_sidecar(root)
    height, width = (int(v) for v in info["features"][DEPTH]["shape"][:2])
    camera = side["camera"] if side else Intrinsics.zed_mini(width, height)
    if (camera.height, camera.width) != (height, width):
        raise LeRobotImportError(
            f"{root / SIDECAR_PATH}: camera {camera.width}x{camera.height}, expected {width}x{height} "
            f"(the depth frames' size in {INFO_PATH})"
        )
    rate = side["rate_hz"] if side else float(info["fps"])

    def demos() -> Iterator[Demo]:
        by_file: dict[Path, list[Episode]] = {}
        for ep in episodes:
            by_file.setdefault(ep.data_file, []).append(ep)
        for path, eps in by_file.items():
            table = _read_parquet(path)
            if "episode_index" not in table.column_names:
                raise LeRobotImportError(f"{path}: no 'episode_index' column, expected one per frame")
            episode_index = _vectors(table, "episode_index", 1, str(path), np.int64)[:, 0]
            for ep in eps:
                rows = np.flatnonzero(episode_index == ep.index)
                yield _episode_demo(table.take(rows), ep, info, side, rgb, f"lerobot:{root.name}")

    return camera, rate, demos()


def import_lerobot(path, out, append: bool = False, overwrite: bool = False, rgb: bool = False) -> int:
    """Imports the LeRobotDataset v3.0 folder ``path`` into the demo file ``out``; returns the frames written.

    An existing ``out`` is refused unless ``append`` (add the demos; camera and rate must match) or
    ``overwrite``. ``rgb`` also imports the colour frames.
    """
    from viden.demofile.file import DemoFileError, DemoWriter, check_out_path

    check_out_path(out, append, overwrite)
    camera, rate, demos = read_lerobot(path, rgb=rgb)
    source = f"lerobot:{Path(path).name}"
    with DemoWriter(out, camera, rate, source=source, append=append, overwrite=overwrite) as writer:
        for demo in demos:
            try:
                writer.add(demo)
            except DemoFileError as e:  # a value the checks above let through: name the dataset it came from
                raise LeRobotImportError(f"{Path(path)}: demo {demo.demo_id!r} cannot be written: {e}") from e
    return writer.frames_written
