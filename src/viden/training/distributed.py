"""What a training run with several processes (``trainer=ddp``) does beyond a single-process one.

Under Lightning's DDP every process (rank) runs ``train(cfg)`` from the start: Lightning starts the other ranks of a
node by running the same command line again (``LOCAL_RANK=1 python train.py ...``), or a cluster starts all of them
(SLURM's tasks, ``torchrun``). Each rank composes the same config, builds the same seeded split and fits the same
normaliser; the ranks differ only in the shard of training windows their ``DistributedSampler`` draws, and the
gradients are averaged over the ranks before every optimizer step, so the EMA weights stay the same on every rank.
The rules kept here:

- **One writer.** Only rank 0 writes the run record (``run.json``) and prints the summary line
  (:func:`is_rank_zero` before the ranks are connected, ``trainer.is_global_zero`` after); Lightning writes
  checkpoints on rank 0 only, and ``viden.training.callbacks.CheckpointOnInterrupt`` takes rank 0's decision.
- **BatchNorm on CPU.** torch's ``SyncBatchNorm`` runs on CUDA devices only: on any other accelerator
  ``trainer.sync_batchnorm`` is turned off, and each rank normalises with its own batch's statistics
  (:func:`trainer_overrides`).
- **No relaunching inside a Hydra sweep.** Lightning starts a node's other ranks by running the command line again;
  in a ``-m`` sweep that command is the whole sweep, so each started rank would run every job. Such a run is
  refused before it starts (:func:`refuse_relaunch_in_sweep`); sweeps of DDP jobs run under SLURM, whose tasks are
  the ranks (``hydra/launcher=submitit_slurm`` with ``tasks_per_node`` = ``trainer.devices``, docs/training.md).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from typing import Any

import lightning as L
import torch

log = logging.getLogger(__name__)

# Where launchers put a process's rank: torchrun / Lightning (RANK, LOCAL_RANK, NODE_RANK), torchrun's node
# (GROUP_RANK), SLURM (SLURM_PROCID) and LSF / jsrun (JSM_NAMESPACE_RANK).
RANK_VARIABLES = ("RANK", "LOCAL_RANK", "NODE_RANK", "GROUP_RANK", "SLURM_PROCID", "JSM_NAMESPACE_RANK")


def is_rank_zero(environ: Mapping[str, str] | None = None) -> bool:
    """Whether this process is rank 0 of its run (True outside a distributed run), from the launcher's environment.

    Valid before the trainer connects the ranks (then ``trainer.is_global_zero`` says the same): a process is rank 0
    when every rank variable a launcher sets (:data:`RANK_VARIABLES`) is absent or 0.
    """
    env = os.environ if environ is None else environ
    return all(int(env.get(name) or 0) == 0 for name in RANK_VARIABLES)


def _on_cuda(accelerator: Any) -> bool:
    """Whether a ``trainer.accelerator`` value runs on CUDA devices on this machine."""
    name = str(accelerator).lower()
    return name == "cuda" or (name in ("gpu", "auto") and torch.cuda.is_available())


def trainer_overrides(trainer_cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The ``lightning.Trainer`` arguments that replace the config's: ``sync_batchnorm=False`` off CUDA.

    Args:
        trainer_cfg: the ``trainer`` config group (``accelerator``, ``sync_batchnorm``, ...).

    Returns:
        keyword arguments for the Trainer (empty when the config stands as it is).
    """
    if trainer_cfg.get("sync_batchnorm") and not _on_cuda(trainer_cfg.get("accelerator", "auto")):
        log.info(
            "trainer.sync_batchnorm is true but trainer.accelerator is %s: SyncBatchNorm runs on CUDA devices only, "
            "so each rank normalises with its own batch's statistics",
            trainer_cfg.get("accelerator"),
        )
        return {"sync_batchnorm": False}
    return {}


def refuse_relaunch_in_sweep(trainer: L.Trainer) -> None:
    """Raises ValueError when the trainer would start more ranks by running the command line of a Hydra sweep again.

    Lightning's script launcher starts ``trainer.devices - 1`` more processes per node with this process's command
    line; a ``-m`` sweep's command line runs the whole sweep, so each of them would run every job.
    """
    from lightning.pytorch.strategies.launchers import _SubprocessScriptLauncher

    launcher = getattr(trainer.strategy, "launcher", None)
    if not isinstance(launcher, _SubprocessScriptLauncher) or launcher.num_processes <= 1:
        return
    if launcher.cluster_environment.creates_processes_externally:  # SLURM, torchrun or a started rank itself
        return
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if HydraConfig.initialized() and HydraConfig.get().get("mode") == RunMode.MULTIRUN:
        raise ValueError(
            f"train: trainer.devices gives {launcher.num_processes} processes per node, and Lightning starts them by "
            "running this command line again, which in a -m sweep runs the whole sweep in each of them: run each DDP "
            "job on its own (without -m), or sweep under SLURM, which starts the ranks itself "
            "(hydra/launcher=submitit_slurm with hydra.launcher.tasks_per_node equal to trainer.devices; "
            "docs/training.md#table-i-on-a-slurm-cluster)"
        )
