"""The training dataset: one sample per (demo, frame t) of one or more demo files, as ``dict[str, Tensor]``.

Keys, shapes and dtypes are exactly those of :mod:`viden.keys` (without the batch axis). The small
arrays of every demo (poses, targets, stamps) are read once at construction; depth is read per sample
from the files, which every process (each DataLoader worker) opens itself, lazily, on first use; an
h5py handle is never used across ``fork``. With ``cache=True`` all depth is loaded once (uint16
millimetres at the policy's image size) by :meth:`WindowDataset.load_cache`, which the DataModule calls
before the workers fork, so they share it.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor
from torch.utils.data import Dataset

from viden import keys
from viden.data.augment import Augment, mirror_sample
from viden.data.depth import normalize_depth, resize_depth
from viden.data.track import DemoTrack
from viden.data.windows import WindowConfig, default_gaps, label_waypoints, make_window, window_starts
from viden.demofile.file import DemoFile
from viden.scan import depth_scan, path_clearance, without_target
from viden.scanmemory import MemorySpec, search_states, window_rasters

log = logging.getLogger(__name__)

DemoRef = tuple[int, str]
"""A demo: (index of its file in ``paths``, demo id)."""


class WindowDataset(Dataset):
    """Training windows of the given demos.

    Args:
        paths: demo files.
        demos: the demos to use as (file index, demo id); ``None`` = every demo of every file.
        window: how windows are cut (context, spacing, horizon, min_future, goal lambda, memory age).
        image_size: (H, W) of the depth given to the policy; other file resolutions are resized.
        max_depth: metres mapped to 1.0.
        augment: training augmentations, ``None`` = none (validation / evaluation).
        deterministic: draw each sample's randomness (goal time) from ``(seed, index)``, so that a
            sample is the same every epoch (validation); otherwise fresh draws from torch's RNG, which
            the DataLoader seeds per worker and epoch.
        seed: see ``deterministic``.
        cache: keep all depth in memory (call :meth:`load_cache`, or it loads on first use).
        memory: ViDEN-M's inputs (:class:`viden.scanmemory.MemorySpec`): each sample then also holds the obstacle
            raster and / or the search state of :data:`viden.keys.MEMORY_KEYS`; None = the paper's inputs only.
            Every frame's scan points (from the depth at ``image_size``) and search state are computed once per
            demo, in memory (nothing is written to disk).
        camera_height: metres above the floor, for demos without a ``camera_height`` attribute (imported
            recordings), used by ``memory``'s scans.
    """

    def __init__(
        self,
        paths: Sequence[str | Path],
        demos: Sequence[DemoRef] | None = None,
        window: WindowConfig | None = None,
        image_size: tuple[int, int] = (96, 96),
        max_depth: float = 10.0,
        augment: Augment | None = None,
        deterministic: bool = False,
        seed: int = 0,
        cache: bool = False,
        memory: MemorySpec | None = None,
        camera_height: float = 0.4,
    ):
        self.paths = [Path(p) for p in paths]
        self.memory = memory
        self.camera_height = float(camera_height)
        self._memory: dict[int, tuple[list[np.ndarray], np.ndarray, np.ndarray]] = {}
        self._cameras: list[tuple] = []  # per demo: (camera at image_size, camera height)
        self.window = window or WindowConfig()
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.max_depth = float(max_depth)
        self.augment = augment
        self.deterministic = deterministic
        self.seed = int(seed)
        self.cache = cache
        self._handles: dict[int, list[DemoFile]] = {}  # pid -> open files of that process
        self._cache: list[np.ndarray] | None = None
        self.demos: list[DemoRef] = []
        self.tasks: list[str] = []
        self.tracks: list[DemoTrack] = []
        wanted = None if demos is None else {(int(i), str(d)) for i, d in demos}
        for i, path in enumerate(self.paths):
            with DemoFile(path) as f:
                for did in f.demo_ids:
                    if wanted is not None and (i, did) not in wanted:
                        continue
                    task = f.meta(did)["task"]
                    height = float(f.meta(did).get("camera_height", self.camera_height))
                    self._cameras.append((f.camera.scaled(self.image_size[1], self.image_size[0]), height))
                    self.demos.append((i, did))
                    self.tasks.append(task)
                    self.tracks.append(DemoTrack.from_arrays(f.arrays(did), task, self.window.target_gate_m))
        if wanted is not None and len(self.demos) != len(wanted):
            missing = sorted(wanted - set(self.demos))[:5]
            raise KeyError(f"WindowDataset: demos {missing} are not in {[str(p) for p in self.paths]}")
        starts = [window_starts(len(tr), self.window, tr.label_end) for tr in self.tracks]
        self._demo = np.concatenate([np.full(len(s), k) for k, s in enumerate(starts)] or [[]]).astype(np.int64)
        self._t = np.concatenate(starts or [[]]).astype(np.int64)
        short = sum(len(s) == 0 for s in starts)
        if short:
            log.info(
                "%d demos shorter than min_future + 1 = %d frames give no window", short, self.window.min_future + 1
            )

    def __len__(self) -> int:
        return int(self._t.shape[0])

    def window_files(self) -> np.ndarray:
        """(N,) int64: the index in ``paths`` of the file each window comes from."""
        files = np.array([i for i, _ in self.demos], dtype=np.int64)
        return files[self._demo] if len(files) else np.zeros(0, dtype=np.int64)

    def sample_ref(self, index: int) -> tuple[DemoRef, int]:
        """The demo and frame t of sample ``index``."""
        return self.demos[int(self._demo[index])], int(self._t[index])

    # -- depth --------------------------------------------------------------------------------------------
    def _files(self) -> list[DemoFile]:
        pid = os.getpid()  # a forked worker never touches its parent's handles (kept referenced, unused)
        if pid not in self._handles:
            self._handles[pid] = [DemoFile(p, validate=False) for p in self.paths]
        return self._handles[pid]

    def _read(self, k: int, frames: np.ndarray) -> np.ndarray:
        """(len(frames), H, W) float32 metres at the policy's image size, read from the file."""
        i, did = self.demos[k]
        return resize_depth(self._files()[i].depth_frames(did, frames), self.image_size)

    def load_cache(self) -> None:
        """Reads all depth of the dataset's demos into memory (uint16 mm, image size)."""
        if self._cache is None:
            mm = (np.rint(self._read(k, np.arange(len(tr))) * 1000.0) for k, tr in enumerate(self.tracks))
            self._cache = [np.minimum(m, 65535).astype(np.uint16) for m in mm]
            mib = sum(c.nbytes for c in self._cache) / 2**20
            log.info("cached %d demos of depth (%.1f MiB)", len(self._cache), mib)
            if self.memory is not None:
                for k in range(len(self.tracks)):
                    self.memory_arrays(k)
            for files in self._handles.values():
                for f in files:
                    f.close()
            self._handles = {}

    def _metres(self, k: int, frames: np.ndarray) -> np.ndarray:
        """(len(frames), H, W) float32 metres at the policy's image size of frames of demo ``k``."""
        if self.cache:
            self.load_cache()
            return self._cache[k][frames].astype(np.float32) / np.float32(1000.0)  # as DemoFile's metres
        uniq, inv = np.unique(frames, return_inverse=True)
        return self._read(k, uniq)[inv]

    def _depth(self, k: int, frames: np.ndarray) -> np.ndarray:
        """(len(frames), H, W) float32 normalised depth of frames of demo ``k``."""
        return normalize_depth(self._metres(k, frames), self.max_depth)

    def memory_arrays(self, k: int) -> tuple[list[np.ndarray], np.ndarray | None, np.ndarray, np.ndarray]:
        """Demo ``k``'s per-frame inputs of ``memory``: scan points (body frame, from the depth at the policy's
        image size), obstacle rasters (T, rows, cols) uint8 (None without ``memory.raster``), search points (T, 2)
        and search flags (T,); computed on first use (every window of a frame has the same raster: it is made once
        per frame, about 1 KB, not once per sample)."""
        if k not in self._memory:
            spec, track = self.memory, self.tracks[k]
            camera, height = self._cameras[k]
            scans = []
            for start in range(0, len(track), 256):
                frames = np.arange(start, min(start + 256, len(track)))
                metres = self._metres(k, frames)
                scans += [
                    depth_scan(m, camera, height, 0.0, spec.min_height, spec.max_height).astype(np.float32)
                    for m in metres
                ]
            rasters = window_rasters(scans, track.pose, track.stamp, spec.memory_s, spec.grid) if spec.raster else None
            search, flags = search_states(track.stamp, track.pose, track.target, track.seen, spec.search_state())
            self._memory[k] = (scans, rasters, search, flags)
        return self._memory[k]

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_handles"] = {}  # spawned workers open their own files
        return state

    # -- samples --------------------------------------------------------------------------------------------
    def _rng(self, index: int) -> np.random.Generator:
        if self.deterministic:
            return np.random.default_rng((self.seed, int(index)))
        return np.random.default_rng(int(torch.randint(0, 2**62, ()).item()))

    def __getitem__(self, index: int) -> dict[str, Tensor]:
        """One sample; see :mod:`viden.keys` for the keys (shapes without the batch axis)."""
        k, t = int(self._demo[index]), int(self._t[index])
        rng = self._rng(index)
        gaps = default_gaps(self.window)
        if self.augment is not None:
            gaps = self.augment.gaps(gaps, rng)
        w = make_window(self.tracks[k], t, self.window, rng, gaps)
        has_memory = w.memory_idx >= 0
        frames = np.append(w.context_idx, w.memory_idx) if has_memory else w.context_idx
        depth = self._depth(k, frames)  # (C+1 [+1], H, W)
        if self.augment is not None:
            depth = self.augment.depth(depth, rng)
        n = len(w.context_idx)
        memory_depth = depth[n] if has_memory else np.zeros(self.image_size, np.float32)
        sample = {
            keys.DEPTH: depth[:n, None],
            keys.TARGET: w.target,
            keys.GOAL: w.goal,
            keys.MEMORY_DEPTH: memory_depth[None],
            keys.MEMORY_TARGET: w.memory_target,
            keys.WAYPOINTS: w.waypoints,
        }
        if self.memory is not None:
            sample.update(self._memory_inputs(k, t))
        if self.augment is not None and self.augment.mirror_p > 0 and rng.random() < self.augment.mirror_p:
            sample = mirror_sample(sample)
        extra = {key: torch.as_tensor(np.array(sample[key], np.float32)) for key in keys.MEMORY_KEYS if key in sample}
        return {
            **extra,
            keys.DEPTH: torch.from_numpy(np.ascontiguousarray(sample[keys.DEPTH])),
            keys.TARGET: torch.from_numpy(sample[keys.TARGET]),
            keys.TARGET_SEEN: torch.from_numpy(w.target_seen),
            keys.GOAL: torch.from_numpy(sample[keys.GOAL]),
            keys.GOAL_MASK: torch.tensor(float(w.goal_mask)),
            keys.MEMORY_DEPTH: torch.from_numpy(np.ascontiguousarray(sample[keys.MEMORY_DEPTH])),
            keys.MEMORY_TARGET: torch.from_numpy(sample[keys.MEMORY_TARGET]),
            keys.MEMORY_AGE: torch.tensor(float(w.memory_age)),
            keys.MEMORY_VALID: torch.tensor(float(w.memory_valid)),
            keys.WAYPOINTS: torch.from_numpy(sample[keys.WAYPOINTS]),
            keys.WAYPOINTS_MASK: torch.from_numpy(w.waypoints_mask),
        }

    def _memory_inputs(self, k: int, t: int) -> dict[str, np.ndarray]:
        """The ``memory`` inputs of frame ``t`` of demo ``k``: SCAN_RASTER (1, R, Cr), SEARCH (2,), SEARCH_VALID ()."""
        spec = self.memory
        _, rasters, search, flags = self.memory_arrays(k)
        out: dict[str, np.ndarray] = {}
        if spec.raster:
            out[keys.SCAN_RASTER] = rasters[t][None].astype(np.float32)
        if spec.search:
            out[keys.SEARCH], out[keys.SEARCH_VALID] = search[t], np.float32(flags[t])
        return out

    def labels(self, max_windows: int | None = None, seed: int = 0) -> tuple[Tensor, Tensor]:
        """Label trajectories of the dataset's windows, straight from the poses (no depth read).

        Args:
            max_windows: subsample (uniformly, without replacement) to at most this many windows.
            seed: of the subsampling.

        Returns:
            waypoints (N, h, 3) float32 and mask (N, h) float32.
        """
        sel = np.arange(len(self))
        if max_windows is not None and len(sel) > max_windows:
            sel = np.sort(np.random.default_rng(seed).choice(len(sel), max_windows, replace=False))
        wps, masks = [], []
        for k in np.unique(self._demo[sel]):
            tr = self.tracks[k]
            wp, m = label_waypoints(tr.pose, self._t[sel][self._demo[sel] == k], self.window.horizon, tr.label_end)
            wps.append(wp)
            masks.append(m)
        h = self.window.horizon
        if not wps:
            return torch.zeros(0, h, 3), torch.zeros(0, h)
        return torch.from_numpy(np.concatenate(wps)), torch.from_numpy(np.concatenate(masks))

    def standing(
        self, steps: int = 16, still_m: float = 0.1, still_rad: float = 0.3, moves_on_m: float = 0.5
    ) -> np.ndarray:
        """Which windows' labels stand still on the way: the walker stays within ``still_m`` metres and
        ``still_rad`` of heading over the label's first ``steps`` real steps, and later in its demo moves on at
        least ``moves_on_m`` metres from where it stood. A walk's final stand next to the person never moves on,
        a look around turns; what is left is the walker stuck in a pocket, where the reachable place nearest its
        goal is where it stands.

        Returns:
            (N,) bool in dataset order.
        """
        waypoints, mask = (a.numpy() for a in self.labels())
        n = np.maximum(1, mask[:, :steps].sum(1).astype(np.int64))
        part = waypoints[:, :steps]
        real = np.arange(part.shape[1])[None, :] < n[:, None]
        dist = np.where(real, np.hypot(part[..., 0], part[..., 1]), 0.0).max(1)
        turn = np.where(real, np.abs(part[..., 2]), 0.0).max(1)
        out = (dist < still_m) & (turn < still_rad)
        for k, track in enumerate(self.tracks):
            rows = np.flatnonzero((self._demo == k) & out)
            if not len(rows):
                continue
            xy = track.pose[:, :2]
            for r in rows:
                t = int(self._t[r])
                out[r] = bool(len(xy) > t + 1 and np.hypot(*(xy[t + 1 :] - xy[t]).T).max() >= moves_on_m)
        return out

    def clearances(
        self,
        steps: int = 16,
        camera_height: float = 0.4,
        min_height: float = 0.1,
        max_height: float = 1.5,
        target_clearance: float = 0.6,
    ) -> np.ndarray:
        """How near each window's label passes to what its current depth frame shows (NavDP's proximity).

        The current frame (at the file's resolution) becomes a floor-plan scan (:func:`viden.scan.depth_scan`,
        camera pitch 0 as hand-held demos are walked); points within ``target_clearance`` of the frame's detected
        target are the person's body and are dropped (a walk ends next to the person), as the runner's candidate
        selection does. The label's first ``steps`` real waypoints are a polyline from the camera, and the result
        is its smallest distance to a scan point (:func:`viden.scan.path_clearance`).

        Args:
            steps: label steps of the path (16 = 1.6 s at 10 Hz).
            camera_height: metres above the floor, for demos without a ``camera_height`` attribute (the
                synthesizer writes each demo's mean height; imported recordings have none).
            min_height, max_height: the band above the floor that counts as an obstacle (m).
            target_clearance: metres.

        Returns:
            (N,) float64 metres in dataset order; inf where the frame shows nothing in the band.
        """
        waypoints, mask = self.labels()
        waypoints, mask = waypoints.numpy(), mask.numpy()
        out = np.full(len(self), np.inf)
        for k, (i, did) in enumerate(self.demos):
            rows = np.flatnonzero(self._demo == k)
            if not len(rows):
                continue
            f = self._files()[i]
            height = float(f.meta(did).get("camera_height", camera_height))
            depth = f.depth_frames(did, self._t[rows])
            track = self.tracks[k]
            for r, t, frame in zip(rows, self._t[rows], depth):
                n = max(1, int(mask[r, :steps].sum()))
                points = depth_scan(frame, f.camera, height, 0.0, min_height, max_height)
                points = without_target(points, track.target[t] if track.seen[t] else None, target_clearance)
                out[r] = path_clearance(waypoints[r : r + 1, :n, :2], points)[0]
        return out
