"""The LightningDataModule: demo files -> seeded train/val split by demo -> window datasets -> loaders.

- **Split** by demo, never by frame, seeded; stratified by task (the same val fraction of task-centric
  and of task-agnostic demos), and independent of ``explore_fraction`` so that runs with different
  kappa are validated on the same demos.
- **kappa** (``explore_fraction``): after the split, the training set keeps all its task-centric demos
  and a seeded random subset of its task-agnostic ("explore") demos such that they make kappa of the
  training demos: n_explore = round(kappa / (1 - kappa) * n_target), capped by what exists (logged
  when the cap binds). kappa = 0 drops them; ``None`` keeps the file's natural mix. Validation keeps
  every demo of its split.
- **Normaliser**: after ``setup("fit")``, ``normalizer`` is a :class:`Normalizer` fitted on the training
  windows' labels only (straight from the poses, subsampled to ``normalizer_windows``).
- **Missing dataset**: a file the user named (``data=h5``) is never written: a missing one is an error that
  says how to make one. Only with ``synthesize`` (``data=sim``, whose ``path`` is the synthesizer's own cache
  under ``data/sim/``) ``prepare_data`` makes a missing file with ``viden.demos.synth.synthesize(path, **synth)``
  and makes again a file that the synthesizer of another version wrote (``source`` attribute,
  ``viden.demos.synth.SYNTH_SOURCE``); files of any other source are never touched. ``synth`` alone (set by
  ``experiment=tiny|quick|paper`` for ``data=sim``) writes nothing.
- **Replay** (fine-tuning, ``viden.training.finetune``): ``replay_share`` of the training windows drawn come from the
  ``replay`` files (the demos a checkpoint was trained on), the rest from ``path``'s training split; validation is
  on ``path``'s demos only. An epoch draws ``len(path's training windows) / (1 - replay_share)`` windows.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, WeightedRandomSampler

from viden.data.augment import Augment
from viden.data.dataset import DemoRef, WindowDataset
from viden.data.normalize import Normalizer
from viden.data.windows import WindowConfig
from viden.demofile.file import DemoFile, DemoFileError
from viden.errors import ConfigError
from viden.scanmemory import MemorySpec

log = logging.getLogger(__name__)


def split_demos(
    demos: Sequence[DemoRef], tasks: Sequence[str], val_fraction: float, seed: int
) -> tuple[list[DemoRef], list[DemoRef]]:
    """Seeded split by demo, stratified by task.

    Each task gives ``round(val_fraction * n)`` demos to validation but keeps at least one for training;
    when rounding leaves validation empty (few demos) one demo of the largest task group goes there.

    Returns:
        (train, val) sorted lists of demos; disjoint.
    """
    rng = np.random.default_rng(seed)
    groups = {task: [d for d, k in zip(demos, tasks) if k == task] for task in sorted(set(tasks))}
    n_val = {task: min(round(val_fraction * len(g)), len(g) - 1) for task, g in groups.items()}
    largest = max(groups, key=lambda task: len(groups[task]), default=None)
    if val_fraction > 0 and largest is not None and sum(n_val.values()) == 0 and len(groups[largest]) > 1:
        n_val[largest] = 1
    train, val = [], []
    for task, group in groups.items():
        order = rng.permutation(len(group))
        val += [group[i] for i in order[: n_val[task]]]
        train += [group[i] for i in order[n_val[task] :]]
    return sorted(train), sorted(val)


def _synth_version(source: str) -> str:
    """The synthesizer named by a ``source`` attribute, without its options: "sim (viden synth v6; {...})" ->
    "sim (viden synth v6"."""
    return re.split(r"[;)]", source, maxsplit=1)[0]


def mix_explore(
    demos: Sequence[DemoRef], tasks: Sequence[str], explore_fraction: float | None, seed: int
) -> list[DemoRef]:
    """Keeps the task-centric demos and enough explore demos to make ``explore_fraction`` of the result."""
    if explore_fraction is None:
        return sorted(demos)
    if not 0.0 <= explore_fraction < 1.0:
        raise ValueError(f"explore_fraction (kappa) must be in [0, 1) or None, got {explore_fraction}")
    target = [d for d, k in zip(demos, tasks) if k != "explore"]
    explore = [d for d, k in zip(demos, tasks) if k == "explore"]
    if not target:
        log.warning("no task-centric demos in the training split: keeping all %d explore demos", len(explore))
        return sorted(explore)
    want = round(explore_fraction / (1.0 - explore_fraction) * len(target))
    if want > len(explore):
        actual = len(explore) / (len(explore) + len(target))
        msg = "explore_fraction %.2f wants %d explore demos, the training split has %d: the fraction is %.2f"
        log.warning(msg, explore_fraction, want, len(explore), actual)
    keep = np.random.default_rng(seed).permutation(len(explore))[: min(want, len(explore))]
    return sorted(target + [explore[i] for i in keep])


class DemoDataModule(L.LightningDataModule):
    """Training and validation windows of one or more demo files.

    Args:
        path: a demo file or a list of them.
        image_size: (H, W) depth size given to the policy.
        context: C past frames besides the current one.
        spacing: frames between context frames.
        horizon: h label steps.
        min_future: fewest real label steps per window.
        goal_lambda: lambda, metres (place_goal).
        memory_max_age: seconds; older detections give no memory (``None`` = no limit).
        target_gate_m: metres; beyond the paper: > 0 drops the sightings taken for something in front of the
            person (``viden.detection.occluder_sighting``), as a runner with the same ``target_gate_m`` does;
            0 = every sighting counts.
        max_depth: metres mapped to 1.0.
        val_fraction: fraction of demos (per task) held out for validation.
        explore_fraction: kappa, share of task-agnostic demos among the training demos (``None`` = as is).
        seed: split, explore subsampling and validation randomness.
        batch_size: per loader.
        num_workers: DataLoader workers (0 = in-process).
        persistent_workers: keep workers between epochs (only when ``num_workers > 0``).
        pin_memory: ``None`` = only when CUDA is available.
        cache: load all depth into memory before the workers start (small datasets).
        augment: training augmentations; ``None`` = none.
        fit_normalizer: fit ``normalizer`` in ``setup("fit")``; else it stays the identity-like default.
        normalizer_windows: most training windows used to fit the normaliser.
        synth: keyword arguments of ``viden.demos.synth.synthesize`` (all but ``path``) to make a missing file.
        turn_weight: training windows whose label turns away (lateral offset beyond ``turn_threshold`` metres at
            step 16) are drawn ``1 + turn_weight`` times as often (sampling with replacement; 0 = plain
            shuffling). The windows that go around something are a minority of every walk.
        turn_threshold: metres.
        near_weight: beyond the paper, NavDP-style: training windows whose label passes within ``near_clearance``
            metres of an obstacle point of the window's current depth frame (:meth:`WindowDataset.clearances`
            over 16 steps, the person's own body left out) get ``near_weight`` added to their sampling weight (0 =
            off). Where an obstacle is close the label's exact line matters most, and such windows are a minority:
            11-13 % of the training windows of the default 300 synthesized demos pass within 1 m.
        near_clearance: metres.
        near_camera_height: metres above the floor of demos without a ``camera_height`` attribute.
        still_weight: beyond the paper: the sampling weight of training windows whose label stands still on the
            way (:meth:`WindowDataset.standing`: under 0.1 m and 0.3 rad over 16 steps, the walk moving on later);
            1 = as every other window, 0 = never drawn. The reactive operator stands where the reachable place
            nearest its goal is under its feet (a search point across a fence, a sighting behind a wing) until
            its goal changes; a policy that imitates the stand has no clock that changes its goal.
        synthesize: ``path`` is the synthesizer's cache (``data=sim``): make it with ``synth`` when missing or
            written by another synthesizer version. False (``data=h5``): the file is the user's, never written.
        memory: ViDEN-M's inputs (``viden.scanmemory.MemorySpec`` or its fields; None = the paper's inputs).
        replay: demo files whose demos (all of them) are drawn beside ``path``'s training demos; read, never written.
        replay_share: share of the training windows drawn from ``replay`` (0 = none; < 1).
    """

    def __init__(
        self,
        path: str | Path | Sequence[str | Path],
        image_size: Sequence[int] = (96, 96),
        context: int = 4,
        spacing: int = 1,
        horizon: int = 32,
        min_future: int = 8,
        goal_lambda: float = 2.5,
        memory_max_age: float | None = 10.0,
        target_gate_m: float = 0.0,
        max_depth: float = 10.0,
        val_fraction: float = 0.1,
        explore_fraction: float | None = 0.2,
        seed: int = 0,
        batch_size: int = 64,
        num_workers: int = 0,
        persistent_workers: bool = True,
        pin_memory: bool | None = None,
        cache: bool = False,
        augment: Augment | None = None,
        fit_normalizer: bool = True,
        normalizer_windows: int = 20000,
        synth: Mapping | None = None,
        synthesize: bool = False,
        turn_weight: float = 0.0,
        turn_threshold: float = 0.3,
        near_weight: float = 0.0,
        near_clearance: float = 1.0,
        near_camera_height: float = 0.4,
        still_weight: float = 1.0,
        memory: Mapping | MemorySpec | None = None,
        replay: Sequence[str | Path] = (),
        replay_share: float = 0.0,
    ):
        super().__init__()
        self.memory = memory if memory is None or isinstance(memory, MemorySpec) else MemorySpec(**dict(memory))
        self.paths = [Path(p) for p in ([path] if isinstance(path, (str, Path)) else path)]
        self.window = WindowConfig(context, spacing, horizon, min_future, goal_lambda, memory_max_age, target_gate_m)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.max_depth = max_depth
        if not 0.0 <= val_fraction < 1.0:
            raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
        self.val_fraction = val_fraction
        self.explore_fraction = explore_fraction
        self.seed = seed
        self.batch_size = batch_size
        self.num_workers = num_workers
        self.persistent_workers = persistent_workers and num_workers > 0
        self.pin_memory = torch.cuda.is_available() if pin_memory is None else pin_memory
        self.cache = cache
        self.augment = augment
        self.fit_normalizer = fit_normalizer
        self.normalizer_windows = normalizer_windows
        self.synth = dict(synth) if synth is not None else None
        if turn_weight < 0 or turn_threshold < 0:
            raise ValueError(f"turn_weight and turn_threshold must be >= 0, got {turn_weight}, {turn_threshold}")
        self.turn_weight, self.turn_threshold = float(turn_weight), float(turn_threshold)
        for name, value in (("near_weight", near_weight), ("near_clearance", near_clearance)):
            if not value >= 0:
                raise ValueError(f"data.{name} must be >= 0, got {value}")
        if not near_camera_height > 0:
            raise ValueError(f"data.near_camera_height must be > 0 (metres), got {near_camera_height}")
        self.near_weight, self.near_clearance = float(near_weight), float(near_clearance)
        self.near_camera_height = float(near_camera_height)
        if not still_weight >= 0:
            raise ValueError(f"data.still_weight must be >= 0, got {still_weight}")
        self.still_weight = float(still_weight)
        if synthesize and self.synth is None:
            raise ValueError("data.synthesize is true but data.synth is null: expected the synthesizer's arguments")
        self.synthesize = bool(synthesize)
        if self.synthesize and len(self.paths) > 1:  # one synth config makes one file; it would remake the others
            raise ValueError(
                f"data.synthesize is true with {len(self.paths)} files in data.path "
                f"({[str(p) for p in self.paths]}): the synthesizer makes one file from data.synth and would remake "
                "a file of the list that other options made; set data.synthesize=false to train on several files"
            )
        if not 0.0 <= replay_share < 1.0:
            raise ValueError(f"data.replay_share must be in [0, 1), got {replay_share}")
        if replay_share > 0 and not replay:
            raise ValueError(f"data.replay_share is {replay_share} but data.replay names no demo files to replay")
        self.replay_share = float(replay_share)
        self.replay_paths = [Path(p) for p in replay] if self.replay_share > 0 else []
        self.normalizer = Normalizer()
        self.train_set: WindowDataset | None = None
        self.val_set: WindowDataset | None = None
        self._weights: torch.Tensor | None = None

    def prepare_data(self) -> None:
        """Makes missing (or stale) files of the synthesizer's cache; a missing file the user named is an error."""
        for path in self.replay_paths:
            if not path.is_file():
                raise FileNotFoundError(f"demo file {path} (data.replay, the demos replayed) does not exist")
        for path in self.paths:
            if path.is_dir():
                raise FileNotFoundError(f"data.path {path} is a folder, expected a demo file (.h5)")
            if not self.synthesize:
                if not path.exists():
                    raise FileNotFoundError(
                        f"demo file {path} (data.path) does not exist; training never writes a file it is given: "
                        "point data.path at a demo file, make one with `viden synth` / `viden import-bag` / "
                        "`viden import-folder`, or use data=sim (which synthesizes its own file under data/sim/)"
                    )
                continue
            if path.exists() and not self._stale_synthesis(path):
                continue
            try:
                from viden.demos.synth import synthesize
            except ImportError as e:
                raise FileNotFoundError(
                    f"demo file {path} does not exist and the synthesizer viden.demos.synth.synthesize is not "
                    f"available ({e}); make the file with `viden synth` or point data.path at an existing one"
                ) from e
            log.info("synthesizing the dataset %s with %s", path, self.synth)
            synthesize(path=path, **self.synth)

    def _stale_synthesis(self, path: Path) -> bool:
        """Whether ``path`` was written by the synthesizer of another version (its ``source`` starts with "sim" but
        names another version than ``viden.demos.synth.synth_source`` of the requested settings): a cache to make
        again. Other files (imports, recordings) never are.

        Raises:
            ConfigError: ``path`` was written by this version with other synthesis options (hedge_prob, the
                detector, ...): it is another run's data, and it is not replaced.
        """
        try:
            from viden.demos.operator import OperatorParams
            from viden.demos.synth import synth_source
            from viden.sim.detector import DetectorParams
            from viden.sim.suites import OUTDOOR_HEDGE_PROB
        except ImportError:
            return False
        synth = self.synth
        detector = DetectorParams.from_dict(synth.get("detector"))
        expected = synth_source(
            detector,
            synth.get("scene_start_prob", 0.0),
            synth.get("operator", "reactive"),
            synth.get("look_s", OperatorParams.look_s),
            synth.get("hedge_prob", OUTDOOR_HEDGE_PROB),
            synth.get("search", OperatorParams.search),
            synth.get("passage_prob", 0.0),
            synth.get("student"),
            synth.get("look_away_rate", 0.0),
        )
        with DemoFile(path, validate=False) as f:
            source = f.source
        if not source.startswith("sim") or source == expected:
            return False
        if _synth_version(source) == _synth_version(expected):
            raise ConfigError(
                f"{path}: synthesized with other options ({source!r}) than this run asks for ({expected!r}); it is not "
                "replaced: give this run a data.path of its own (the findings' commands name one per option), or "
                "remove the file to make it again"
            )
        log.warning("%s was synthesized by another version (%r, now %r): synthesizing it again", path, source, expected)
        return True

    def _all_demos(self) -> tuple[list[DemoRef], list[str]]:
        demos, tasks = [], []
        for i, path in enumerate(self.paths):
            with DemoFile(path) as f:
                for did in f.demo_ids:
                    demos.append((i, did))
                    tasks.append(f.meta(did)["task"])
        return demos, tasks

    def _dataset(self, demos: list[DemoRef], train: bool) -> WindowDataset:
        ds = WindowDataset(
            self.paths + (self.replay_paths if train else []),
            demos,
            self.window,
            self.image_size,
            self.max_depth,
            augment=self.augment if train else None,
            deterministic=not train,
            seed=self.seed,
            cache=self.cache,
            memory=self.memory,
            camera_height=self.near_camera_height,
        )
        if self.cache:
            ds.load_cache()  # before the workers fork, so they share it
        return ds

    def setup(self, stage: str | None = None) -> None:
        """Splits the demos and builds the datasets; fits the normaliser for ``stage="fit"``."""
        if self.train_set is not None:
            return
        demos, tasks = self._all_demos()
        if not demos:
            raise DemoFileError(f"{', '.join(str(p) for p in self.paths)}: no demos to train on, expected at least one")
        train, val = split_demos(demos, tasks, self.val_fraction, self.seed)
        task_of = dict(zip(demos, tasks))
        train = mix_explore(train, [task_of[d] for d in train], self.explore_fraction, self.seed)
        replayed = self._replay_demos()
        train = train + replayed
        self.train_demos, self.val_demos = train, val
        self.train_set = self._dataset(train, train=True)
        self.val_set = self._dataset(val, train=False) if val else None
        n_val = len(self.val_set) if self.val_set else 0
        msg = "data: %d train demos (%d windows), %d val demos (%d windows)"
        log.info(msg, len(train), len(self.train_set), len(val), n_val)
        if replayed:
            msg = "data: %d of the train demos replayed from %s, drawn as %.0f %% of the training windows"
            log.info(msg, len(replayed), ", ".join(str(p) for p in self.replay_paths), 100 * self.replay_share)
        if stage in (None, "fit") and self.fit_normalizer:
            waypoints, mask = self.train_set.labels(self.normalizer_windows, self.seed)
            if self.augment is not None and self.augment.mirror_p > 0:  # mirrored samples: a symmetric range
                mirrored = waypoints.clone()
                mirrored[..., 1:3] = -mirrored[..., 1:3]
                waypoints, mask = torch.cat([waypoints, mirrored]), torch.cat([mask, mask])
            try:
                self.normalizer = Normalizer.fit(waypoints, mask)
            except ValueError as e:  # no steps to fit on, or NaN / inf labels: a property of the demos
                files = ", ".join(str(p) for p in self.paths)
                raise DemoFileError(
                    f"{files}: the action normaliser cannot be fitted on the {len(train)} training demos' "
                    f"{len(self.train_set)} windows: {e}"
                ) from e

    def _replay_demos(self) -> list[DemoRef]:
        """Every demo of the replay files, indexed after ``path``'s files."""
        demos = []
        for j, path in enumerate(self.replay_paths):
            with DemoFile(path) as f:
                demos += [(len(self.paths) + j, did) for did in f.demo_ids]
        return demos

    def replayed(self) -> torch.Tensor:
        """(N,) bool: which training windows come from the replay files."""
        return torch.from_numpy(self.train_set.window_files() >= len(self.paths))

    def _loader(self, ds: WindowDataset, shuffle: bool, sampler=None) -> DataLoader:
        return DataLoader(
            ds,
            batch_size=self.batch_size,
            shuffle=shuffle and sampler is None,
            sampler=sampler,
            num_workers=self.num_workers,
            persistent_workers=self.persistent_workers,
            pin_memory=self.pin_memory,
        )

    def turn_weights(self) -> torch.Tensor:
        """(N,) sampling weight of every training window: ``1 + turn_weight`` where the label turns away."""
        waypoints, _ = self.train_set.labels()  # in dataset order
        step = min(16, waypoints.shape[1]) - 1
        turning = waypoints[:, step, 1].abs() > self.turn_threshold
        return 1.0 + self.turn_weight * turning.double()

    def sample_weights(self) -> torch.Tensor:
        """(N,) sampling weight of every training window: :meth:`turn_weights` plus ``near_weight`` where the label
        passes within ``near_clearance`` of what the window's depth shows; with ``replay_share`` > 0 each group's
        weights (replayed windows, new ones) scaled to sum to its share."""
        weights = self.turn_weights()
        if self.turn_weight > 0:
            share = float((weights > 1).double().mean())
            msg = "turning windows (%.0f %% of %d) drawn %.1fx as often"
            log.info(msg, 100 * share, len(weights), 1 + self.turn_weight)
        if self.near_weight > 0:
            clearance = self.train_set.clearances(camera_height=self.near_camera_height)
            near = torch.from_numpy(clearance < self.near_clearance)
            log.info(
                "windows passing within %.2f m of an obstacle (%.0f %% of %d): sampling weight + %.1f",
                self.near_clearance, 100 * float(near.double().mean()), len(near), self.near_weight,
            )  # fmt: skip
            weights = weights + self.near_weight * near.double()
        if self.still_weight != 1.0:
            still = torch.from_numpy(self.train_set.standing())
            log.info(
                "windows whose label stands still on the way (%.1f %% of %d): sampling weight x %g",
                100 * float(still.double().mean()), len(still), self.still_weight,
            )  # fmt: skip
            weights = torch.where(still, weights * self.still_weight, weights)
        if self.replay_share > 0:
            replayed = self.replayed()
            for group, share in ((replayed, self.replay_share), (~replayed, 1.0 - self.replay_share)):
                if group.any():
                    weights[group] *= share / float(weights[group].sum())
        return weights

    def train_dataloader(self) -> DataLoader:
        sampler = None
        if self.turn_weight > 0 or self.near_weight > 0 or self.still_weight != 1.0 or self.replay_share > 0:
            if self._weights is None:  # the clearances read every frame once: kept for the following epochs
                self._weights = self.sample_weights()
            n = len(self._weights)
            if self.replay_share > 0:  # an epoch: the new windows' count, plus the replay's share of the draws
                n = max(1, round(int((~self.replayed()).sum()) / (1.0 - self.replay_share)))
            generator = torch.Generator().manual_seed(self.seed)
            sampler = WeightedRandomSampler(self._weights, n, replacement=True, generator=generator)
        return self._loader(self.train_set, shuffle=True, sampler=sampler)

    def val_dataloader(self) -> DataLoader | list:
        return self._loader(self.val_set, shuffle=False) if self.val_set is not None else []
