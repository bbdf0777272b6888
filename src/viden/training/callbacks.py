"""Training callbacks of our own (the stock ones are configured in ``conf/callbacks``)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import lightning as L

log = logging.getLogger(__name__)


class CheckpointOnInterrupt(L.Callback):
    """Writes ``<dirpath>/<filename>.ckpt`` when training stops on an exception (Ctrl-C, OOM, a crash).

    Unlike Lightning's ``OnExceptionCheckpoint`` it never deletes the file after a run that ended
    normally (that one removes its checkpoint at teardown, and it also turns ``ckpt_path=None`` into
    an automatic resume), so pointed at ``last`` it leaves ``last.ckpt`` exactly where the run stopped:
    resume with ``ckpt_path=<run>/checkpoints/last.ckpt``.
    """

    def __init__(self, dirpath: str, filename: str = "last"):
        self.path = Path(dirpath) / f"{filename}.ckpt"

    def on_exception(self, trainer: L.Trainer, pl_module: L.LightningModule, exception: BaseException) -> None:
        if trainer.state.fn != "fit":
            return
        trainer.save_checkpoint(self.path)
        name = type(exception).__name__
        log.info("training stopped by %s at step %d: saved %s", name, trainer.global_step, self.path)

    def state_dict(self) -> dict[str, Any]:
        return {}
