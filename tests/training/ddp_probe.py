"""What the DDP tests look at inside the ranks of a ``python train.py trainer=ddp`` run (given as callbacks and a
model on the command line, so the subprocesses import them from here).

- :class:`RankProbe` writes, per rank, into ``folder``: the training windows its sampler draws each epoch and the
  labels of the batches it trained on, every checkpoint file it wrote, and its normaliser and EMA weights at the end.
- :class:`PlainPolicy` is a regression policy whose loss is the mean of per-sample losses that depend on nothing but
  their own sample (no BatchNorm, no dropout, no random draws): two ranks with half-batches then take the same
  optimizer steps as one process with the whole batch, to float rounding. (The models' ``masked_mse`` divides by
  the batch's count of valid label steps instead, which differs between two half-batches and their union.)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import lightning as L
import torch
from torch import Tensor, nn

from viden import keys
from viden.data.normalize import Normalizer
from viden.models.baselines import ACTION_DIM, BCConvMLPConfig, RegressionPolicy
from viden.models.encoders import MLP


class RankProbe(L.Callback):
    """Records what each rank drew, trained on and wrote, as ``<folder>/rank<r>.json`` and ``rank<r>.pt``."""

    def __init__(self, folder: str):
        self.folder = Path(folder)
        self.record: dict[str, Any] = {"epochs": {}, "batches": [], "writes": []}

    def setup(self, trainer: L.Trainer, pl_module: L.LightningModule, stage: str) -> None:
        io = trainer.strategy.checkpoint_io
        save = io.save_checkpoint

        def recorded(checkpoint: dict, path: Any, *args: Any, **kwargs: Any) -> None:
            self.record["writes"].append(Path(path).name)
            save(checkpoint, path, *args, **kwargs)

        io.save_checkpoint = recorded

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        loader = trainer.train_dataloader
        dataset = loader.dataset
        self.record.update(
            rank=trainer.global_rank, world_size=trainer.world_size, n_windows=len(dataset),
            train_demos=[list(d) for d in trainer.datamodule.train_demos],
        )  # fmt: skip
        order = [int(i) for i in loader.sampler]  # the epoch's order: the sampler's epoch is set before this hook
        labels = [float(dataset[i][keys.WAYPOINTS].sum()) for i in order]
        self.record["epochs"][str(trainer.current_epoch)] = {"order": order, "labels": labels}

    def on_train_batch_start(self, trainer: L.Trainer, pl_module: L.LightningModule, batch: dict, batch_idx: int):
        sums = batch[keys.WAYPOINTS].flatten(1).sum(1)
        self.record["batches"].append([trainer.current_epoch, batch_idx, sums.tolist()])

    def teardown(self, trainer: L.Trainer, pl_module: L.LightningModule, stage: str) -> None:
        rank = trainer.global_rank
        self.folder.mkdir(parents=True, exist_ok=True)
        (self.folder / f"rank{rank}.json").write_text(json.dumps(self.record))
        state = {
            "normalizer": {k: v.cpu() for k, v in pl_module.policy.normalizer.state_dict().items()},
            "ema": {k: v.detach().cpu() for k, v in pl_module.ema_policy.state_dict().items()},
            "ema_step": int(pl_module.ema.step),
            "global_step": trainer.global_step,
        }
        torch.save(state, self.folder / f"rank{rank}.pt")


class PlainPolicy(RegressionPolicy):
    """Average-pooled depth frames and targets -> MLP -> the (B, h, 4) trajectory; each output depends on its own
    sample only, and training draws nothing at random. Takes BC-ConvMLP's config (``model=bc_convmlp``)."""

    def __init__(self, config: BCConvMLPConfig, normalizer: Normalizer | None = None):
        super().__init__(normalizer)
        self.config = cfg = config
        n = cfg.context + 1
        self.pool = nn.AdaptiveAvgPool2d(4)
        self.head = MLP((n * 16 + 3 * n, *cfg.hidden, cfg.horizon * ACTION_DIM))

    def forward(self, obs: dict[str, Tensor], goal_mask: Tensor) -> Tensor:
        depth = self.pool(obs[keys.DEPTH].flatten(1, 2)).flatten(1)  # (B, 16 (C+1))
        seen = obs[keys.TARGET_SEEN][..., None]
        target = torch.cat([obs[keys.TARGET] * seen / self.config.target_scale, seen], dim=-1).flatten(1)
        return self.head(torch.cat([depth, target], dim=-1)).reshape(-1, self.config.horizon, ACTION_DIM)

    def compute_loss(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The mean over samples of each sample's squared error over its valid label steps. Returns {"loss": scalar}."""
        actions = self.normalizer.normalize(batch[keys.WAYPOINTS])  # (B, h, 4)
        w = batch[keys.WAYPOINTS_MASK].to(actions.dtype)[..., None].expand_as(actions)
        error = ((self(batch, batch[keys.GOAL_MASK]) - actions) ** 2 * w).sum((1, 2)) / w.sum((1, 2)).clamp_min(1.0)
        return {"loss": error.mean()}
