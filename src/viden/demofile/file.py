"""The demo file: one HDF5 file per dataset, holding many demonstrations.

The layout (the root's and each demo group's attributes, the datasets with their dtypes and shapes) is the
table of :mod:`viden.demofile.layout`: this module's reader checks it, ``viden info --schema`` prints it and
``docs/design.md#demo-file`` shows it. A demo's group may carry further scalar attributes (``Demo.attrs``).

Depth conversion on write (metres float32 -> uint16 mm): NaN, +-inf and values <= 0 become 0 (invalid);
finite values beyond ``camera.max_depth`` are **clipped** to ``max_depth`` (``docs/design.md#frames-and-units``),
so that "far" stays distinguishable from "no measurement" for the networks; the rest is
``round(metres * 1000)``, capped at 65535. A ``uint16`` depth array is taken as millimetres as-is (importers
use this to avoid a float copy), with the same clipping at ``max_depth``. On read, depth is
``mm / 1000`` as float32 metres, so a millimetre depth survives a round trip bit-exactly.

Writing is streaming and atomic: :class:`DemoWriter` writes into a temporary file beside the target
(a copy of the existing file when appending) and renames it over the target only when the ``with`` block
ends without an exception; otherwise the temporary file is removed and the original is untouched. A
temporary file left by a writer that was killed (``.<name>.<host>-<pid>.<random>.tmp``, its process gone)
is removed by the next writer of the same target. A target that is a folder is refused, and so is an
existing file unless the writer appends to it or was told to replace it (``overwrite``; the importers and
``viden synth`` default to refusing: ``--force``).
Compression: gzip level 1 with the shuffle filter. Measured on real Kinect depth resized to 96x96 (+-3 mm
noise), one core: raw 18.1 KiB/frame; lzf+shuffle 10.7 KiB, ~21k random frame reads/s; gzip-1+shuffle
9.6 KiB, ~13k reads/s, ~4k frame writes/s; gzip-4 barely smaller and slower. gzip wins on portability (any
HDF5 reader has it; lzf is h5py-only) at a read speed far above what training needs
(``benchmarks/bench_data_io.py``).

Reading validates the whole layout on open (attributes, dtypes, shapes, lengths, tasks, stamps, and the
values the writer checks: finite poses, finite targets where visible, a finite rate) and raises
:class:`DemoFileError` naming the file, the demo, the field, the value found and what was expected.
:class:`DemoFile` opens the HDF5 file lazily and pickles as its path, so each DataLoader worker reopens it.
"""

from __future__ import annotations

import contextlib
import glob
import json
import logging
import math
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

import h5py
import numpy as np

from viden.camera import Intrinsics
from viden.demofile.demo import TASKS, Demo
from viden.demofile.layout import DATASETS, DEMO_ATTRIBUTES, DOC, FORMAT_VERSION, ROOT_ATTRIBUTES, DatasetSpec

log = logging.getLogger(__name__)

COMPRESSION = {"compression": "gzip", "compression_opts": 1, "shuffle": True}
DEMO_ID_RE = re.compile(r"^[A-Za-z0-9_-]+$")
_RESERVED_ATTRS = tuple(a.name for a in DEMO_ATTRIBUTES)
MAX_DEMO_FRAMES = 10_000_000  # one demo of 278 hours at 10 Hz; its stamps alone are 80 MB
MAX_EXPANSION = 1100  # deflate never shrinks data more than about 1032 : 1
MIN_CHECKED_BYTES = 64 << 20  # datasets claiming less than this are read without looking at their storage
_REQUIRED = tuple(d for d in DATASETS if d.required)
_OPTIONAL = tuple(d for d in DATASETS if not d.required)


class DemoFileError(ValueError):
    """A demo file (or a demo being written) is malformed; the message names file, demo, field and value."""


def _layout_error(message: str) -> DemoFileError:
    """An error about the file's structure, pointing to the page that describes it."""
    return DemoFileError(f"{message}; see {DOC}")


def depth_to_mm(depth: np.ndarray, max_depth: float) -> np.ndarray:
    """(T, H, W) float metres (or uint16 mm) -> uint16 mm with the module's invalid/clipping rules."""
    max_mm = min(65535, round(max_depth * 1000.0))
    if depth.dtype == np.uint16:
        return np.minimum(depth, np.uint16(max_mm))
    d = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(d) & (d > 0)
    mm = np.where(valid, np.rint(np.clip(np.where(valid, d, 0.0), 0.0, max_depth) * 1000.0), 0.0)
    return np.minimum(mm, max_mm).astype(np.uint16)


def mm_to_depth(mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres -> float32 metres (0 stays 0 = invalid)."""
    return mm.astype(np.float32) / np.float32(1000.0)


def _where(path: Path, demo_id: str | None = None, field: str | None = None) -> str:
    s = f"{path}"
    if demo_id is not None:
        s += f": demo {demo_id!r}"
    if field is not None:
        s += f", field {field!r}"
    return s


def _check_demo(demo: Demo, camera: Intrinsics, path: Path) -> None:
    """Validates an in-memory demo before it is written; raises DemoFileError."""
    did = demo.demo_id
    if not isinstance(did, str) or not DEMO_ID_RE.match(did):
        raise DemoFileError(
            f"{_where(path)}: demo id {did!r} is not a valid group name (expected letters, digits, '_' or '-')"
        )
    if demo.task not in TASKS:
        raise DemoFileError(f"{_where(path, did, 'task')}: got {demo.task!r}, expected one of {TASKS}")
    T = len(demo.stamp) if demo.stamp is not None else 0
    if T < 1:
        raise DemoFileError(f"{_where(path, did, 'stamp')}: demo has no frames, expected T >= 1")
    for spec in _REQUIRED:
        a = np.asarray(getattr(demo, spec.name))
        shape = spec.expected_shape(T, camera.height, camera.width, a.shape)
        if a.shape != shape:
            raise DemoFileError(f"{_where(path, did, spec.name)}: shape {a.shape}, expected {shape} (T from stamp)")
    if demo.rgb is not None:
        rgb = np.asarray(demo.rgb)
        if rgb.ndim != 4 or rgb.shape[0] != T or rgb.shape[3] != 3 or rgb.dtype != np.uint8:
            raise DemoFileError(f"{_where(path, did, 'rgb')}: {rgb.dtype} {rgb.shape}, expected uint8 ({T}, h, w, 3)")
    if demo.bbox is not None and np.asarray(demo.bbox).shape != (T, 4):
        raise DemoFileError(f"{_where(path, did, 'bbox')}: shape {np.asarray(demo.bbox).shape}, expected ({T}, 4)")
    if demo.demonstrated is not None and np.asarray(demo.demonstrated).shape != (T,):
        raise DemoFileError(
            f"{_where(path, did, 'demonstrated')}: shape {np.asarray(demo.demonstrated).shape}, expected ({T},)"
        )
    _check_stamps(np.asarray(demo.stamp, dtype=np.float64), path, did)
    _check_values(np.asarray(demo.pose), np.asarray(demo.target), np.asarray(demo.target_visible), path, did)


def _check_values(pose: np.ndarray, target: np.ndarray, visible: np.ndarray, path: Path, did: str) -> None:
    """Finite odometry in every frame, and a finite target in every frame marked visible (on write and read)."""
    bad = np.flatnonzero(~np.isfinite(np.asarray(pose, dtype=np.float64)).all(axis=1))
    if bad.size:
        raise DemoFileError(
            f"{_where(path, did, 'pose')}: frame {bad[0]} is {np.asarray(pose)[bad[0]].tolist()} "
            f"({bad.size} such frames), expected finite odometry"
        )
    bad = np.flatnonzero(np.asarray(visible, dtype=bool) & ~np.isfinite(np.asarray(target, dtype=np.float64)).all(1))
    if bad.size:
        raise DemoFileError(
            f"{_where(path, did, 'target')}: frame {bad[0]} is marked visible but target is "
            f"{np.asarray(target)[bad[0]].tolist()}, expected finite values"
        )


def _check_stamps(stamp: np.ndarray, path: Path, did: str) -> None:
    if stamp.size > 1:
        steps = np.diff(stamp)
        bad = np.flatnonzero(~(steps > 0))
        if bad.size:
            i = int(bad[0])
            raise DemoFileError(
                f"{_where(path, did, 'stamp')}: stamp[{i + 1}] = {float(stamp[i + 1])!r} after "
                f"stamp[{i}] = {float(stamp[i])!r}, expected strictly increasing stamps"
            )
    if not np.isfinite(stamp).all():
        raise DemoFileError(f"{_where(path, did, 'stamp')}: contains NaN/inf, expected finite seconds")


def check_out_path(
    path, append: bool = False, overwrite: bool = False, how: str = "append=True adds demos, overwrite=True replaces it"
) -> Path:
    """Raises :class:`DemoFileError` unless ``path`` may be written as a demo file; returns it as a Path.

    A folder is never a demo file; an existing file is only written when appended to (it must then be a valid
    demo file) or when ``overwrite``.

    Args:
        path: the demo file to write.
        append: the writer will add to an existing file.
        overwrite: the writer may replace an existing file.
        how: what the caller can do about an existing file (named in the error).
    """
    path = Path(path)
    if path.is_dir():
        raise DemoFileError(f"{path}: is a folder, expected the path of a demo file (.h5) to write")
    if path.exists() and not (append or overwrite):
        raise DemoFileError(f"{path}: exists already and would be replaced; refused ({how})")
    if path.exists() and append:
        DemoFile(path).close()  # validates it
    return path


def _tmp_prefix(path: Path) -> str:
    """``.<name>.<host>-`` : the temporary files of ``path``'s writers on this host (the pid follows)."""
    host = re.sub(r"[^A-Za-z0-9]", "-", socket.gethostname()) or "host"
    return f".{path.name}.{host}-"


def _remove_orphans(path: Path) -> None:
    """Removes the temporary files of ``path`` left by writers on this host whose process has gone (killed)."""
    prefix = _tmp_prefix(path)
    for tmp in path.parent.glob(f"{glob.escape(prefix)}*.tmp"):
        pid = tmp.name[len(prefix) :].split(".", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            log.info("removing %s, left by a writer (pid %s) that is gone", tmp, pid)
            tmp.unlink(missing_ok=True)
        except PermissionError:  # the process exists (someone else's)
            continue


def _write_root_attrs(f: h5py.File, camera: Intrinsics, rate_hz: float, source: str) -> None:
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["rate_hz"] = float(rate_hz)
    f.attrs["camera"] = json.dumps(camera.to_dict())
    f.attrs["source"] = str(source)


class DemoWriter:
    """Writes demos into a demo file, one group per :meth:`add`, atomically on close.

    Use as a context manager::

        with DemoWriter("data/x.h5", Intrinsics.zed_mini(), 10.0, "sim") as w:
            for demo in demos:
                w.add(demo)

    Args:
        path: the demo file to create (or extend with ``append=True``).
        camera: intrinsics of the depth frames; every demo's depth must be (T, camera.height, camera.width).
        rate_hz: frame rate of the demos.
        source: free text for the file's ``source`` attribute.
        append: keep the demos of an existing file (its camera and rate must match). A missing file is created.
        overwrite: replace an existing file (when not appending); False refuses one (:func:`check_out_path`).
    """

    def __init__(
        self, path, camera: Intrinsics, rate_hz: float, source: str, append: bool = False, overwrite: bool = True
    ):
        self.path = check_out_path(path, append, overwrite)
        self.camera = camera
        self.rate_hz = float(rate_hz)
        self.source = str(source)
        self.append = append
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise DemoFileError(f"{self.path}: rate_hz = {rate_hz!r}, expected a positive number")
        self._file: h5py.File | None = None
        self._tmp: Path | None = None
        self.frames_written = 0
        self.demos_written = 0

    def __enter__(self) -> DemoWriter:
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def open(self) -> None:
        """Creates the temporary file (a copy of the existing one when appending)."""
        if self._file is not None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        _remove_orphans(self.path)
        prefix = f"{_tmp_prefix(self.path)}{os.getpid()}."
        fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self._tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the final file the usual permissions
        try:
            if self.append and self.path.exists():
                with DemoFile(self.path) as old:  # validates the existing file before extending it
                    if old.camera != self.camera:
                        raise DemoFileError(
                            f"{self.path}: camera {old.camera.to_dict()} in the file, {self.camera.to_dict()} given; "
                            "expected the same camera to append"
                        )
                    if not math.isclose(old.rate_hz, self.rate_hz):
                        raise DemoFileError(
                            f"{self.path}: rate_hz {old.rate_hz} in the file, {self.rate_hz} given; expected equal"
                        )
                shutil.copyfile(self.path, self._tmp)
                self._file = h5py.File(self._tmp, "a")
            else:
                self._file = h5py.File(self._tmp, "w")
                _write_root_attrs(self._file, self.camera, self.rate_hz, self.source)
        except BaseException:
            self.abort()
            raise

    def add(self, demo: Demo) -> None:
        """Validates ``demo`` and writes it as one group; refuses a duplicate id."""
        if self._file is None:
            raise RuntimeError("DemoWriter.add() outside its `with` block (or after close)")
        _check_demo(demo, self.camera, self.path)
        if demo.demo_id in self._file:
            raise DemoFileError(f"{_where(self.path, demo.demo_id)}: a demo with this id exists already")
        T, H, W = len(demo.stamp), self.camera.height, self.camera.width
        g = self._file.create_group(demo.demo_id)
        g.attrs["task"] = demo.task
        g.attrs["environment"] = str(demo.environment)
        g.attrs["source"] = str(demo.source)
        for k, v in demo.attrs.items():
            if k in _RESERVED_ATTRS:
                raise DemoFileError(f"{_where(self.path, demo.demo_id, 'attrs')}: extra attr {k!r} is reserved")
            g.attrs[k] = v
        for spec in DATASETS:
            value = getattr(demo, spec.name)
            if value is None:  # an optional dataset the demo leaves out (_check_demo refused a missing required one)
                continue
            if spec.name == "depth":
                data = depth_to_mm(np.asarray(value), self.camera.max_depth)
                g.create_dataset("depth", data=data, chunks=(1, H, W), **COMPRESSION)
            elif spec.name == "rgb":
                data = np.asarray(value, dtype=spec.dtype)
                g.create_dataset("rgb", data=data, chunks=(1, *data.shape[1:]), **COMPRESSION)
            else:
                g.create_dataset(spec.name, data=np.asarray(value, dtype=spec.dtype))
        self.frames_written += T
        self.demos_written += 1
        log.debug("wrote demo %s (%d frames) to %s", demo.demo_id, T, self._tmp)

    def close(self) -> None:
        """Finishes the file and renames it over the target (refused when it would hold no demos)."""
        if self._file is None:
            return
        if len(self._file) == 0:
            self.abort()
            raise DemoFileError(f"{self.path}: no demos were written, expected at least one; the file was not made")
        try:
            self._file.close()
            self._file = None
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self._tmp = None

    def abort(self) -> None:
        """Drops everything written since :meth:`open`; the target file is left as it was."""
        if self._file is not None:
            try:
                self._file.close()
            except Exception:  # the file is being thrown away; a second error would hide the first
                log.debug("closing the aborted temporary file failed", exc_info=True)
            self._file = None
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)
            self._tmp = None


def write_demos(
    path,
    demos: Iterable[Demo],
    camera: Intrinsics,
    rate_hz: float,
    source: str,
    append: bool = False,
    progress: bool = False,
) -> int:
    """Writes demos (consumed one at a time, so a generator keeps memory flat). Returns the number written."""
    if progress:
        from tqdm import tqdm

        demos = tqdm(demos, desc=f"writing {Path(path).name}", unit="demo")
    with DemoWriter(path, camera, rate_hz, source, append=append) as w:
        for demo in demos:
            w.add(demo)
        return w.demos_written


class DemoFile:
    """A demo file opened read-only; validated on open; cheap to reopen (pickles as its path).

    Attributes:
        path: the file.
        camera: intrinsics of the depth frames.
        rate_hz: frame rate.
        source: the file's source attribute.
        demo_ids: group names, sorted.
    """

    def __init__(self, path, validate: bool = True):
        self.path = Path(path)
        self._file: h5py.File | None = None
        self._lengths: dict[str, int] = {}
        self._datasets: dict[str, h5py.Dataset] = {}
        f = self._h5()
        try:
            self._read_root(f)
            self.demo_ids = sorted(f.keys())
            if validate and not self.demo_ids:
                raise DemoFileError(f"{self.path}: holds no demos, expected at least one demo group")
            for did in self.demo_ids:
                self._lengths[did] = self._check_group(f, did) if validate else int(f[did]["stamp"].shape[0])
        except (OSError, KeyError, RuntimeError) as e:  # h5py reports a damaged file as one of these
            self.close()
            raise DemoFileError(f"{self.path}: unreadable or truncated HDF5 ({e})") from e
        except DemoFileError:
            self.close()
            raise

    # -- opening ----------------------------------------------------------------------------------------
    def _h5(self) -> h5py.File:
        if self._file is None:
            if not self.path.exists():
                raise DemoFileError(f"{self.path}: no such demo file")
            try:
                self._file = h5py.File(self.path, "r")
            except OSError as e:
                raise DemoFileError(f"{self.path}: not a readable HDF5 demo file (truncated or corrupt?): {e}") from e
        return self._file

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_file"] = None  # each process (DataLoader worker) reopens the file lazily
        state["_datasets"] = {}
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    def close(self) -> None:
        self._datasets = {}
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> DemoFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()

    # -- validation -------------------------------------------------------------------------------------
    def _read_root(self, f: h5py.File) -> None:
        a = f.attrs
        for attr in ROOT_ATTRIBUTES:
            if attr.name not in a:
                raise DemoFileError(f"{self.path}: root attribute {attr.name!r} missing; expected the layout of {DOC}")
        version = a["format_version"]
        if not isinstance(version, (int, np.integer)) or int(version) != FORMAT_VERSION:
            raise _layout_error(f"{self.path}: format_version = {version!r}, expected {FORMAT_VERSION}")
        rate = a["rate_hz"]
        if not isinstance(rate, (float, int, np.floating, np.integer)) or not 0 < float(rate) < math.inf:
            raise DemoFileError(f"{self.path}: rate_hz = {_as_py(rate)!r}, expected a positive finite number")
        self.rate_hz = float(rate)
        try:
            self.camera = Intrinsics.from_dict(json.loads(_as_str(a["camera"])))
        except (ValueError, TypeError) as e:
            raise DemoFileError(f"{self.path}: camera = {a['camera']!r} is not valid intrinsics JSON ({e})") from e
        self.source = _as_str(a["source"])

    def _check_group(self, f: h5py.File, did: str) -> int:
        g = f[did]
        if not isinstance(g, h5py.Group):
            raise _layout_error(f"{_where(self.path, did)}: is a {type(g).__name__}, expected a demo group")
        for name in _RESERVED_ATTRS:
            if name not in g.attrs:
                raise _layout_error(f"{_where(self.path, did, name)}: attribute missing")
        task = _as_str(g.attrs["task"])
        if task not in TASKS:
            raise DemoFileError(f"{_where(self.path, did, 'task')}: got {task!r}, expected one of {TASKS}")
        if "stamp" not in g:
            raise _layout_error(f"{_where(self.path, did, 'stamp')}: dataset missing")
        T = int(g["stamp"].shape[0]) if isinstance(g["stamp"], h5py.Dataset) and g["stamp"].ndim == 1 else -1
        for spec in _REQUIRED:
            if spec.name not in g:
                raise _layout_error(f"{_where(self.path, did, spec.name)}: dataset missing")
            self._check_ds(g[spec.name], did, spec, T)
        for spec in _OPTIONAL:
            if spec.name in g:
                self._check_ds(g[spec.name], did, spec, T)
        if T < 1:
            raise DemoFileError(f"{_where(self.path, did, 'stamp')}: demo has no frames, expected T >= 1")
        if T > MAX_DEMO_FRAMES:
            raise DemoFileError(
                f"{_where(self.path, did, 'stamp')}: {T} frames, expected at most {MAX_DEMO_FRAMES} "
                f"({MAX_DEMO_FRAMES / 36000:.0f} hours at 10 Hz) in one demo"
            )
        for spec in DATASETS:
            if spec.name in g:
                self._check_stored(g[spec.name], did)
        _check_stamps(g["stamp"][()], self.path, did)
        _check_values(g["pose"][()], g["target"][()], g["target_visible"][()], self.path, did)
        return T

    def _check_ds(self, ds, did: str, spec: DatasetSpec, frames: int) -> None:
        """Checks one dataset against its row of the layout table (dtype, then shape)."""
        name = spec.name
        if not isinstance(ds, h5py.Dataset):
            raise _layout_error(f"{_where(self.path, did, name)}: is a group, expected a dataset")
        if ds.dtype != spec.dtype:
            raise _layout_error(f"{_where(self.path, did, name)}: dtype {ds.dtype}, expected {spec.dtype}")
        shape = spec.expected_shape(frames, self.camera.height, self.camera.width, ds.shape)
        if ds.shape != shape:
            raise _layout_error(
                f"{_where(self.path, did, name)}: shape {ds.shape}, expected {shape} "
                f"(T = len(stamp), depth H x W = camera {self.camera.height} x {self.camera.width})"
            )

    def _check_stored(self, ds: h5py.Dataset, did: str) -> None:
        """Refuses a dataset whose shape claims far more data than the file stores for it (nothing is read).

        A dataset that was never written reads back as its fill value at the size its shape claims: a small
        file could then make a reader allocate terabytes. Data written through deflate is at most about
        1000 times its stored size, so a claim beyond :data:`MAX_EXPANSION` times the stored bytes is not data.
        """
        claimed = int(ds.size) * ds.dtype.itemsize
        if claimed <= MIN_CHECKED_BYTES:
            return
        stored = int(ds.id.get_storage_size())
        if claimed > MAX_EXPANSION * stored:
            raise DemoFileError(
                f"{_where(self.path, did, ds.name.rsplit('/', 1)[-1])}: shape {ds.shape} claims {claimed} bytes but "
                f"the file stores {stored} bytes of it (the file is {self.path.stat().st_size} bytes); expected "
                f"data written into it (at most {MAX_EXPANSION} times its stored size); see {DOC}"
            )

    # -- access -----------------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.demo_ids)

    def __iter__(self) -> Iterator[Demo]:
        for did in self.demo_ids:
            yield self[did]

    def __contains__(self, demo_id: str) -> bool:
        return demo_id in self._lengths

    def length(self, demo_id: str) -> int:
        """Number of frames of a demo (no I/O)."""
        self._check_id(demo_id)
        return self._lengths[demo_id]

    def _check_id(self, demo_id: str) -> None:
        if demo_id not in self._lengths:
            raise KeyError(f"{self.path}: no demo {demo_id!r}; the file holds {self.demo_ids[:10]}...")

    def _group(self, demo_id: str) -> h5py.Group:
        self._check_id(demo_id)
        return self._h5()[demo_id]

    def meta(self, demo_id: str) -> dict:
        """{"task", "environment", "source", "length"} plus the demo's extra attributes."""
        g = self._group(demo_id)
        out = {k: _as_py(v) for k, v in g.attrs.items()}
        out["length"] = self._lengths[demo_id]
        return out

    def shapes(self, demo_id: str) -> dict[str, tuple[int, ...]]:
        """The shape of each dataset the demo holds, optional ones (``rgb``, ``bbox``, ``demonstrated``) included;
        reads no frames."""
        g = self._group(demo_id)
        return {spec.name: tuple(g[spec.name].shape) for spec in DATASETS if spec.name in g}

    def arrays(self, demo_id: str) -> dict[str, np.ndarray]:
        """The small per-frame arrays: pose (T, 3), target (T, 2), target_visible (T,), stamp (T,), and
        demonstrated (T,) where the demo has it."""
        g = self._group(demo_id)
        names = ("pose", "target", "target_visible", "stamp", *(("demonstrated",) if "demonstrated" in g else ()))
        return {k: g[k][()] for k in names}

    def depth_frames(self, demo_id: str, idx: np.ndarray) -> np.ndarray:
        """Depth of frames ``idx`` (any order, repeats allowed) as (len(idx), H, W) float32 metres."""
        ds = self._datasets.get(demo_id)
        if ds is None or self._file is None:  # h5py object lookups cost ~50 us each: cache the dataset handle
            ds = self._datasets[demo_id] = self._group(demo_id)["depth"]
        T = self._lengths[demo_id]
        idx = [int(j) + T if j < 0 else int(j) for j in np.asarray(idx).reshape(-1)]
        if any(not 0 <= j < T for j in idx):
            raise IndexError(f"{_where(self.path, demo_id, 'depth')}: frame index out of range [0, {T}): {idx}")
        out = np.empty((len(idx), self.camera.height, self.camera.width), dtype=np.uint16)
        try:
            for i, j in enumerate(idx):  # one chunk per frame; ds[j] measured faster than read_direct here
                out[i] = ds[j]
        except OSError as e:
            raise DemoFileError(f"{_where(self.path, demo_id, 'depth')}: cannot read frames ({e})") from e
        return mm_to_depth(out)

    def __getitem__(self, demo_id: str) -> Demo:
        g = self._group(demo_id)
        meta = self.meta(demo_id)
        try:
            a = self.arrays(demo_id)
            depth = mm_to_depth(g["depth"][()])
            rgb = g["rgb"][()] if "rgb" in g else None
            bbox = g["bbox"][()] if "bbox" in g else None
        except OSError as e:
            raise DemoFileError(f"{_where(self.path, demo_id)}: cannot read ({e})") from e
        extra = {k: v for k, v in meta.items() if k not in (*_RESERVED_ATTRS, "length")}
        return Demo(
            demo_id=demo_id,
            depth=depth,
            task=meta["task"],
            environment=meta["environment"],
            source=meta["source"],
            rgb=rgb,
            bbox=bbox,
            attrs=extra,
            **a,
        )


def _as_str(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _as_py(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v
