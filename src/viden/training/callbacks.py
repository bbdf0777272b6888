"""Training callbacks of our own (the stock ones are configured in ``conf/callbacks``), and the rule that a
run never rolls a checkpoint back: it never writes one behind the checkpoint already on disk."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import lightning as L
import torch
from lightning.pytorch.callbacks import ModelCheckpoint

from viden.models.io import CheckpointError
from viden.training.module import NonFiniteLossError

log = logging.getLogger(__name__)


def checkpoint_step(path: str | Path) -> int:
    """The optimizer steps done (``global_step``) of a Lightning checkpoint file.

    Raises:
        CheckpointError: the file is missing, unreadable or has no ``global_step``.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception as e:  # a damaged or foreign file, reported by torch / zip / pickle in many ways
        raise CheckpointError(f"{path}: not a readable Lightning checkpoint ({type(e).__name__}: {e})") from e
    step = ckpt.get("global_step") if isinstance(ckpt, dict) else None
    if not isinstance(step, int):
        raise CheckpointError(f"{path}: global_step = {step!r}, expected a Lightning checkpoint's step count")
    return step


def _step_on_disk(path: Path) -> int | None:
    """``checkpoint_step`` of ``path``, or None when there is no readable checkpoint there (nothing to protect)."""
    if not path.is_file():
        return None
    try:
        return checkpoint_step(path)
    except CheckpointError as e:
        log.warning("%s", e)
        return None


def last_checkpoints(callbacks: list) -> list[Path]:
    """The ``last`` checkpoint files that the given callbacks write (ModelCheckpoint ``save_last``, ours)."""
    paths = []
    for cb in callbacks:
        if isinstance(cb, ModelCheckpoint) and cb.save_last and cb.dirpath:
            paths.append(Path(cb.dirpath) / f"{cb.CHECKPOINT_NAME_LAST}{cb.FILE_EXTENSION}")
        elif isinstance(cb, (CheckpointOnInterrupt, CheckpointAtEnd)):
            paths.append(cb.path)
    return sorted(set(paths))


def refuse_rollback(callbacks: list, ckpt_path: str | Path | None) -> None:
    """Raises :class:`CheckpointError` before training when the run would replace a checkpoint with an earlier one.

    A run starts at step 0, or at the step of the checkpoint it resumes (``checkpoint=``); when a ``last``
    checkpoint it writes already holds a later step (another run's, in the same ``hydra.run.dir``), its first
    save would roll that checkpoint back.
    """
    start = checkpoint_step(ckpt_path) if ckpt_path else 0
    for path in last_checkpoints(callbacks):
        on_disk = _step_on_disk(path)
        if on_disk is not None and on_disk > start:
            raise CheckpointError(
                f"{path}: holds step {on_disk} and this run starts at step {start}, so its checkpoints would replace "
                f"it with earlier ones; resume with checkpoint={path}, or give the run another folder (hydra.run.dir)"
            )


class CheckpointOnInterrupt(L.Callback):
    """Writes ``<dirpath>/<filename>.ckpt`` when training stops on an exception (Ctrl-C, OOM, a crash).

    Unlike Lightning's ``OnExceptionCheckpoint`` it never deletes the file after a run that ended
    normally (that one removes its checkpoint at teardown, and it also turns ``checkpoint=None`` into
    an automatic resume), so pointed at ``last`` it leaves ``last.ckpt`` exactly where the run stopped:
    resume with ``checkpoint=<run>/checkpoints/last.ckpt``.

    It writes nothing when training had not started (an error while preparing the data or restoring a
    resumed checkpoint: the trainer's state is not the run's), when the file on disk holds a later step
    (never a rollback), and when the loss became non-finite (the weights may have diverged).
    """

    def __init__(self, dirpath: str, filename: str = "last"):
        self.path = Path(dirpath) / f"{filename}.ckpt"
        self._started = False

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._started = True  # after a resumed run's state is restored

    def on_exception(self, trainer: L.Trainer, pl_module: L.LightningModule, exception: BaseException) -> None:
        name = type(exception).__name__
        if trainer.state.fn != "fit" or not self._started:
            log.info("stopped by %s before training started: %s not written", name, self.path)
            return
        if isinstance(exception, NonFiniteLossError):
            log.info("stopped by a non-finite loss: %s not written", self.path)
            return
        # Every rank of a DDP run stops here; saving is collective, so all follow rank 0's reading of the file
        # (another rank may read it while rank 0 writes it).
        on_disk = trainer.strategy.broadcast(_step_on_disk(self.path) if trainer.is_global_zero else None)
        if on_disk is not None and on_disk > trainer.global_step:
            log.warning(
                "stopped by %s at step %d: %s holds step %d, kept", name, trainer.global_step, self.path, on_disk
            )
            return
        trainer.save_checkpoint(self.path)  # written by rank 0
        if trainer.is_global_zero:
            log.info("training stopped by %s at step %d: saved %s", name, trainer.global_step, self.path)

    def state_dict(self) -> dict[str, Any]:
        return {}


class CheckpointAtEnd(L.Callback):
    """Writes ``<dirpath>/<filename>.ckpt`` when training ends normally at a later step than the file holds.

    ``ModelCheckpoint(save_last=True, every_n_train_steps=n)`` writes ``last.ckpt`` every n steps only, so a run
    whose step count is no multiple of n (``max_steps``, or the end of its last epoch) ended with a ``last.ckpt``
    up to n - 1 steps behind its weights: the last steps of the schedule were trained and lost. Pointed at
    ``last``, this makes ``last.ckpt`` the run's final weights. An interrupted run is left to
    :class:`CheckpointOnInterrupt`.
    """

    def __init__(self, dirpath: str, filename: str = "last"):
        self.path = Path(dirpath) / f"{filename}.ckpt"

    def on_train_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.state.fn != "fit" or trainer.interrupted:
            return
        on_disk = trainer.strategy.broadcast(_step_on_disk(self.path) if trainer.is_global_zero else None)
        if on_disk is not None and on_disk >= trainer.global_step:
            return
        trainer.save_checkpoint(self.path)  # written by rank 0
        if trainer.is_global_zero:
            log.info("training ended at step %d: saved %s", trainer.global_step, self.path)

    def state_dict(self) -> dict[str, Any]:
        return {}
