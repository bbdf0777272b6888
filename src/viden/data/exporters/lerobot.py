"""Export of a demo file as a LeRobotDataset v3.0 folder (the layout of :mod:`viden.data.importers.lerobot`).

One demo is one episode; frames go to ``data/chunk-CCC/file-FFF.parquet`` (one row group per episode, a new
file once one passes ``data_files_size_in_mb``, a new chunk every ``chunks_size`` files). Depth is an image
feature holding a 16-bit PNG of millimetres (``info: {is_depth_map: true, depth_unit: "mm"}``): LeRobot's
videos are 8-bit colour, and a PNG keeps the demo file's millimetres exactly. Colour frames, when every demo
has them at one size, are a second image feature (PNG).

``observation.state`` is the pose (x, y, yaw; float32, what a LeRobot policy reads) and ``action`` the step to
the next frame in the body frame of this one (dx, dy, dyaw; zeros at an episode's last frame). What LeRobot has
no field for goes in extra columns (``observation.target``, ``observation.target_visible``,
``observation.bbox``, the float64 ``viden.pose`` and ``viden.stamp`` that make the way back exact) and in the
sidecar ``meta/viden.json`` (camera, rate, each demo's id, task, environment, source and attributes).
``timestamp`` is ``frame_index / fps``, as LeRobot's recorder writes it; the demo's own stamps are
``viden.stamp``. Statistics are min, max, mean, std and count (LeRobot's quantiles are left out); depth
statistics are in millimetres, colour in [0, 1].
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from viden.camera import Intrinsics
from viden.data.exporters.output import ExportError, check_out_folder, folder_output
from viden.data.importers.lerobot import (
    ACTION,
    BBOX,
    CODEBASE_VERSION,
    DATA_PATH,
    DEPTH,
    EPISODES_PATH,
    INDEX_COLUMNS,
    INFO_PATH,
    POSE,
    RGB,
    SIDECAR_FORMAT,
    SIDECAR_PATH,
    SIDECAR_VERSION,
    STAMP,
    STATE,
    STATS_PATH,
    TARGET,
    TASK_TEXT,
    TASKS_PATH,
    VISIBLE,
)
from viden.demofile.demo import Demo
from viden.geometry import se2_relative

log = logging.getLogger(__name__)

CHUNKS_SIZE = 1000  # files per chunk folder
DATA_FILES_SIZE_IN_MB = 100  # a data file is closed once it passes this size
VIDEO_FILES_SIZE_IN_MB = 200  # LeRobot's default; this export writes no videos
ROBOT_TYPE = "handheld"
IMAGE_NAMES = ["height", "width", "channels"]


def is_lerobot_dataset(folder: Path) -> bool:
    """Whether ``folder`` holds a LeRobot dataset (the only kind of folder an export replaces)."""
    return (folder / INFO_PATH).is_file()


def features(camera: Intrinsics, rgb_shape: tuple[int, ...] | None, bbox: bool) -> dict:
    """The ``features`` of ``meta/info.json``: key -> {dtype, shape, names[, info]}."""
    out = {
        DEPTH: {
            "dtype": "image",
            "shape": [camera.height, camera.width, 1],
            "names": IMAGE_NAMES,
            "info": {"is_depth_map": True, "depth_unit": "mm"},
        }
    }
    if rgb_shape is not None:
        out[RGB] = {"dtype": "image", "shape": list(rgb_shape), "names": IMAGE_NAMES}
    out[STATE] = {"dtype": "float32", "shape": [3], "names": ["x", "y", "yaw"]}
    out[ACTION] = {"dtype": "float32", "shape": [3], "names": ["dx", "dy", "dyaw"]}
    out[TARGET] = {"dtype": "float32", "shape": [2], "names": ["x", "y"]}
    out[VISIBLE] = {"dtype": "bool", "shape": [1], "names": None}
    if bbox:
        out[BBOX] = {"dtype": "float32", "shape": [4], "names": ["u_min", "v_min", "u_max", "v_max"]}
    out[POSE] = {"dtype": "float64", "shape": [3], "names": ["x", "y", "yaw"]}
    out[STAMP] = {"dtype": "float64", "shape": [1], "names": None}
    out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for key in INDEX_COLUMNS[1:]:
        out[key] = {"dtype": "int64", "shape": [1], "names": None}
    return out


class Stats:
    """Running min, max, mean, std and count of one feature, per channel (images) or per component."""

    def __init__(self) -> None:
        self.n = 0
        self.sum = self.sumsq = self.min = self.max = None

    def add(self, values: np.ndarray) -> None:
        """values: (N, C) samples of C channels or components."""
        v = values.astype(np.float64)
        s, sq, lo, hi = v.sum(0), (v * v).sum(0), v.min(0), v.max(0)
        if self.n == 0:
            self.sum, self.sumsq, self.min, self.max = s, sq, lo, hi
        else:
            self.sum, self.sumsq = self.sum + s, self.sumsq + sq
            self.min, self.max = np.minimum(self.min, lo), np.maximum(self.max, hi)
        self.n += len(v)

    def merge(self, other: Stats) -> None:
        self.n, n = self.n + other.n, self.n
        if n == 0:
            self.sum, self.sumsq, self.min, self.max = other.sum, other.sumsq, other.min, other.max
        else:
            self.sum, self.sumsq = self.sum + other.sum, self.sumsq + other.sumsq
            self.min, self.max = np.minimum(self.min, other.min), np.maximum(self.max, other.max)

    def result(self, image: bool, scale: float = 1.0) -> dict[str, list]:
        """{min, max, mean, std, count} as JSON lists; an image's as (C, 1, 1) per LeRobot's convention."""
        mean = self.sum / self.n
        std = np.sqrt(np.maximum(self.sumsq / self.n - mean * mean, 0.0))
        out = {k: v / scale for k, v in (("min", self.min), ("max", self.max), ("mean", mean), ("std", std))}
        shaped = {k: (v[:, None, None] if image else v).tolist() for k, v in out.items()}
        return {**shaped, "count": [self.n]}


def _columns(demo: Demo, camera: Intrinsics, fps: int, episode: int, start: int, task: int, keys: dict):
    """(the frame columns of one demo: key -> array or list of image structs, key -> (N, C) samples for stats)."""
    from viden.data.imagefiles import encode_png
    from viden.demofile.file import depth_to_mm

    T = len(demo)
    mm = depth_to_mm(demo.depth, camera.max_depth)
    pose = np.asarray(demo.pose, np.float64)
    action = np.zeros((T, 3))
    action[:-1] = se2_relative(pose[:-1], pose[1:])
    visible = np.asarray(demo.target_visible, bool)
    target = np.where(visible[:, None], np.nan_to_num(np.asarray(demo.target, np.float32)), 0.0)
    cols: dict = {DEPTH: [{"bytes": encode_png(f), "path": None} for f in mm]}
    samples = {DEPTH: mm.reshape(-1, 1)}
    if RGB in keys:
        cols[RGB] = [{"bytes": encode_png(f), "path": None} for f in demo.rgb]
        samples[RGB] = np.asarray(demo.rgb).reshape(-1, 3)
    cols[STATE] = pose.astype(np.float32)
    cols[ACTION] = action.astype(np.float32)
    cols[TARGET] = target.astype(np.float32)
    cols[VISIBLE] = visible
    if BBOX in keys:
        bbox = np.zeros((T, 4), np.float32) if demo.bbox is None else np.asarray(demo.bbox, np.float32)
        cols[BBOX] = np.where(np.isfinite(bbox).all(1, keepdims=True), bbox, 0.0).astype(np.float32)
    cols[POSE] = pose
    cols[STAMP] = np.asarray(demo.stamp, np.float64)
    cols["timestamp"] = (np.arange(T) / fps).astype(np.float32)
    cols["frame_index"] = np.arange(T, dtype=np.int64)
    cols["episode_index"] = np.full(T, episode, np.int64)
    cols["index"] = start + np.arange(T, dtype=np.int64)
    cols["task_index"] = np.full(T, task, np.int64)
    samples.update({k: np.asarray(v).reshape(T, -1) for k, v in cols.items() if k not in samples})
    return cols, samples


def _table(cols: dict, keys: dict):
    """pyarrow table of the frame columns, typed as LeRobot's features (fixed-size lists, image structs)."""
    import pyarrow as pa

    image = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    arrays = {}
    for key, spec in keys.items():
        v = cols[key]
        if spec["dtype"] == "image":
            arrays[key] = pa.array(v, type=image)
        elif spec["shape"] == [1]:
            arrays[key] = pa.array(np.asarray(v).reshape(-1))
        else:
            flat = pa.array(np.ascontiguousarray(v).reshape(-1))
            arrays[key] = pa.FixedSizeListArray.from_arrays(flat, spec["shape"][0])
    return pa.table(arrays)


def _stats_json(stats: dict[str, Stats], keys: dict) -> dict:
    return {k: s.result(keys[k]["dtype"] == "image", 255.0 if k == RGB else 1.0) for k, s in stats.items() if s.n}


def _tasks_table(tasks: list[str]):
    """``meta/tasks.parquet``: task_index and the task text, which pandas (and so LeRobot) reads as the index."""
    import pyarrow as pa

    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    pandas = {  # pandas' parquet metadata: "task" is the frame's index, as LeRobot writes the file
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
             "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }  # fmt: skip
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas).encode()})


def _plan(f) -> tuple[tuple[int, ...] | None, bool, list[str]]:
    """(the colour frames' shape or None, whether any demo has boxes, the tasks in order of first use)."""
    shapes = {did: f.shapes(did) for did in f.demo_ids}
    with_rgb = [did for did in f.demo_ids if "rgb" in shapes[did]]
    rgb_shape = shapes[with_rgb[0]]["rgb"][1:] if with_rgb else None
    for did in f.demo_ids:
        if with_rgb and shapes[did].get("rgb", (0, None))[1:] != rgb_shape:
            found = shapes[did].get("rgb", (0, "none"))[1:]
            raise ExportError(
                f"{f.path}: demo {did!r}, field 'rgb': {found}, but demo {with_rgb[0]!r} has colour frames of "
                f"{rgb_shape}; LeRobot needs the same features in every episode"
            )
    bbox = any("bbox" in shapes[did] for did in f.demo_ids)
    tasks = list(dict.fromkeys(TASK_TEXT[f.meta(did)["task"]] for did in f.demo_ids))
    return rgb_shape, bbox, tasks


class _DataFiles:
    """The data parquet files: one row group per episode, a new file past the size limit, chunks of files."""

    def __init__(self, root: Path):
        self.root = root
        self.chunk = self.file = self.size = 0
        self.writer = None

    def write(self, table) -> tuple[int, int]:
        """Appends one episode's table; returns the (chunk, file) index it went to."""
        import pyarrow.parquet as pq

        if self.writer is not None and self.size + table.nbytes > DATA_FILES_SIZE_IN_MB * 2**20:
            self.close()
            self.file += 1
            if self.file == CHUNKS_SIZE:
                self.chunk, self.file = self.chunk + 1, 0
        if self.writer is None:
            path = self.root / DATA_PATH.format(chunk_index=self.chunk, file_index=self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(path, table.schema, compression="snappy")
        self.writer.write_table(table)
        self.size += table.nbytes
        return self.chunk, self.file

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer, self.size = None, 0


def _episode_row(episode: int, demo: Demo, where: tuple[int, int], start: int, stats: dict) -> dict:
    """One row of ``meta/episodes``."""
    row = {
        "episode_index": episode,
        "tasks": [TASK_TEXT[demo.task]],
        "length": len(demo),
        "data/chunk_index": where[0],
        "data/file_index": where[1],
        "dataset_from_index": start,
        "dataset_to_index": start + len(demo),
        "meta/episodes/chunk_index": 0,
        "meta/episodes/file_index": 0,
    }
    for key, st in stats.items():
        row.update({f"stats/{key}/{name}": v for name, v in st.items()})
    return row


def _record(episode: int, demo: Demo) -> dict:
    """The sidecar's record of one demo: what LeRobot has no field for."""
    return {
        "episode_index": episode,
        "demo_id": demo.demo_id,
        "task": demo.task,
        "environment": demo.environment,
        "source": demo.source,
        "has_bbox": demo.bbox is not None,
        "attrs": {k: v.item() if isinstance(v, np.generic) else v for k, v in demo.attrs.items()},
    }


def export_lerobot(path, out, overwrite: bool = False) -> tuple[int, int]:
    """Writes the demo file ``path`` as a LeRobotDataset v3.0 folder ``out``; returns (episodes, frames).

    ``out`` must not exist, or be empty, or (with ``overwrite``) hold a LeRobot dataset, which is replaced.
    The folder appears only when everything was written (:func:`viden.data.exporters.output.folder_output`).
    Demos are read and written one at a time.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from viden.demofile.file import DemoFile

    out = check_out_folder(out, overwrite, "LeRobot", is_lerobot_dataset, source=path)
    with DemoFile(path) as f:
        fps = round(f.rate_hz)
        if abs(fps - f.rate_hz) > 1e-6:
            raise ExportError(f"{f.path}: rate_hz = {f.rate_hz}, expected a whole number of frames per second (fps)")
        rgb_shape, bbox, tasks = _plan(f)
        keys = features(f.camera, rgb_shape, bbox)
        with folder_output(out) as tmp:
            data = _DataFiles(tmp)
            total = {k: Stats() for k in keys}
            episodes, records, frames = [], [], 0
            try:
                for episode, did in enumerate(f.demo_ids):
                    demo = f[did]
                    cols, samples = _columns(
                        demo, f.camera, fps, episode, frames, tasks.index(TASK_TEXT[demo.task]), keys
                    )
                    where = data.write(_table(cols, keys))
                    stats = {k: Stats() for k in keys}
                    for k, s in stats.items():
                        s.add(samples[k])
                        total[k].merge(s)
                    episodes.append(_episode_row(episode, demo, where, frames, _stats_json(stats, keys)))
                    records.append(_record(episode, demo))
                    frames += len(demo)
            finally:
                data.close()
            episodes_file = tmp / EPISODES_PATH.format(chunk_index=0, file_index=0)
            episodes_file.parent.mkdir(parents=True)
            pq.write_table(pa.Table.from_pylist(episodes), episodes_file)
            pq.write_table(_tasks_table(tasks), tmp / TASKS_PATH)
            info = {
                "codebase_version": CODEBASE_VERSION,
                "robot_type": ROBOT_TYPE,
                "total_episodes": len(episodes),
                "total_frames": frames,
                "total_tasks": len(tasks),
                "chunks_size": CHUNKS_SIZE,
                "data_files_size_in_mb": DATA_FILES_SIZE_IN_MB,
                "video_files_size_in_mb": VIDEO_FILES_SIZE_IN_MB,
                "fps": fps,
                "splits": {"train": f"0:{len(episodes)}"},
                "data_path": DATA_PATH,
                "video_path": None,
                "features": keys,
            }
            _write_json(tmp / INFO_PATH, info)
            _write_json(tmp / STATS_PATH, _stats_json(total, keys))
            sidecar = {"format": SIDECAR_FORMAT, "version": SIDECAR_VERSION, "camera": f.camera.to_dict()}
            sidecar.update({"rate_hz": f.rate_hz, "source": f.source, "episodes": records})
            _write_json(tmp / SIDECAR_PATH, sidecar)
    log.info("%s: %d episodes, %d frames", out, len(episodes), frames)
    return len(episodes), frames


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=4) + "\n")
