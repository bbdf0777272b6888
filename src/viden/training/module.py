"""``PolicyModule``: the one LightningModule for every policy. It only adds steps, logging, optimisers and EMA.

- Training: ``policy.compute_loss(batch)["loss"]``; the EMA copy (ema-pytorch) is updated after every
  optimizer step. Gradient clipping is the Trainer's (``gradient_clip_val``). A non-finite loss stops
  training with a :class:`NonFiniteLossError` before the optimizer step (the weights stay finite).
- Validation, with the EMA weights: the loss, and trajectories sampled with fixed per-batch noise,
  denormalised to metres and scored (ADE, FDE, final heading error) twice: with each sample's own goal
  (``val/ade`` ...) and with every goal masked (``val/ade_masked`` ...). A few trajectories are plotted
  for loggers that take images (TensorBoard, W&B; CSV gets none). Under DDP every logged figure is the mean over
  the ranks (``sync_dist``), and the EMA weights, updated on every rank from the same averaged gradients, are the
  same on all.
- Normaliser: at ``setup("fit")`` the policy adopts ``trainer.datamodule.normalizer`` (fitted on the
  training split) unless ``adopt_normalizer`` is False; a resumed run then restores the saved one.
- Checkpoints carry ``checkpoint["viden"]`` (see ``viden.models.io``): the resolved config and the
  policy's Hydra config, so ``viden.models.io.load_policy`` needs only the path. At ``setup("fit")`` the config
  gets ``trained_on`` (``viden.training.record``) when the datamodule names its demo files (``paths``): their
  names, sha256, frame rate and camera, the context spacing, and viden's version and git commit.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import lightning as L
import torch
from ema_pytorch import EMA
from torch import Tensor, nn

from viden import keys
from viden.models.io import checkpoint_meta
from viden.training.metrics import trajectory_errors
from viden.training.record import check_finetune_data, training_record

log = logging.getLogger(__name__)

WEIGHTS_PREFIX = "policy."
EMA_PREFIX = "ema.ema_model."


class NonFiniteLossError(FloatingPointError):
    """Training stopped because the loss became NaN or infinite (before an optimizer step spreads it)."""


class PolicyModule(L.LightningModule):
    """Trains a policy (a plain ``nn.Module`` with ``compute_loss`` / ``predict`` / ``normalizer``).

    Args:
        policy: the policy to train.
        optimizer: partial ``optimizer(params) -> Optimizer`` (e.g. AdamW).
        scheduler: partial ``scheduler(optimizer, total_steps=...) -> LRScheduler`` stepped every optimizer
            step (``total_steps`` = the Trainer's estimated stepping batches), or None.
        ema_beta: EMA decay (paper: 0.999).
        ema_update_after_step: optimizer steps during which the EMA just copies the weights.
        val_num_steps: DDIM steps for validation samples (None = the policy's default).
        n_plot: validation trajectories plotted per epoch (0 = none).
        adopt_normalizer: take the datamodule's fitted normaliser at ``setup("fit")``.
        config: the resolved run config (plain dict), stored in checkpoints.
        model_cfg: the policy's Hydra config (plain dict with ``_target_``), stored in checkpoints.
    """

    def __init__(
        self,
        policy: nn.Module,
        optimizer: Callable[..., torch.optim.Optimizer],
        scheduler: Callable[..., Any] | None = None,
        ema_beta: float = 0.999,
        ema_update_after_step: int = 100,
        val_num_steps: int | None = None,
        n_plot: int = 4,
        adopt_normalizer: bool = True,
        config: dict | None = None,
        model_cfg: dict | None = None,
    ):
        super().__init__()
        self.policy = policy
        self.optimizer_factory = optimizer
        self.scheduler_factory = scheduler
        # include_online_model=False: the EMA does not register the policy a second time in state_dict.
        self.ema = EMA(
            policy, beta=ema_beta, update_after_step=ema_update_after_step, update_every=1, include_online_model=False
        )
        self.val_num_steps = val_num_steps
        self.n_plot = n_plot
        self.adopt_normalizer = adopt_normalizer
        self.run_config = config or {}
        self.model_cfg = model_cfg or {}

    @property
    def ema_policy(self) -> nn.Module:
        """The EMA copy of the policy (used for validation, checkpoints' ``ema`` weights and deployment)."""
        return self.ema.ema_model

    def setup(self, stage: str) -> None:
        dm = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
        if stage == "fit" and self.adopt_normalizer and getattr(dm, "normalizer", None) is not None:
            self.policy.set_normalizer(dm.normalizer)
            self.ema_policy.set_normalizer(dm.normalizer)
        if stage == "fit" and getattr(dm, "paths", None):  # after prepare_data: the files exist
            window = getattr(dm, "window", None)
            data = self.run_config.get("data") or {}
            context = window.context if window is not None else data.get("context", 0)
            spacing = window.spacing if window is not None else data.get("spacing", 1)
            self.run_config["trained_on"] = training_record(dm.paths, context, spacing)
            if getattr(dm, "replay_paths", None):  # the demos replayed beside the new ones
                replayed = training_record(dm.replay_paths, context, spacing)["demo_files"]
                self.run_config["trained_on"]["replayed"] = replayed
            if self.run_config.get("finetuned_from"):  # before any step: the new demos fit the starting checkpoint
                check_finetune_data(self.run_config["finetuned_from"], self.run_config["trained_on"])

    # ---- training ----

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        loss = self.policy.compute_loss(batch)["loss"]
        if not torch.isfinite(loss).all():
            raise NonFiniteLossError(
                f"train/loss is {loss.detach().float().cpu().tolist()} at step {self.global_step} (epoch "
                f"{self.current_epoch}, batch {batch_idx}): training stopped before the weights become non-finite; "
                "check the demo files (`viden info <file>`) and the learning rate (module.optimizer.lr)"
            )
        # sync_dist: under DDP the logged loss is the mean over the ranks' batches, the loss of the global batch
        self.log("train/loss", loss, prog_bar=True, batch_size=batch[keys.WAYPOINTS].shape[0], sync_dist=True)
        return loss

    def optimizer_step(self, *args: Any, **kwargs: Any) -> None:
        super().optimizer_step(*args, **kwargs)
        self.ema.update()  # once per optimizer step, before callbacks (checkpoints) see the batch end

    def configure_optimizers(self) -> Any:
        optimizer = self.optimizer_factory(params=[p for p in self.policy.parameters() if p.requires_grad])
        if self.scheduler_factory is None:
            return optimizer
        total = int(self.trainer.estimated_stepping_batches)
        scheduler = self.scheduler_factory(optimizer, total_steps=max(1, total))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}

    # ---- validation ----

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        policy = self.ema_policy
        b = batch[keys.WAYPOINTS].shape[0]
        self.log("val/loss", policy.compute_loss(batch)["loss"], batch_size=b, sync_dist=True)
        h = batch[keys.WAYPOINTS].shape[1]
        gen = torch.Generator().manual_seed(batch_idx)  # the same noise every epoch: comparable curves
        noise = torch.randn(b, h, 4, generator=gen).to(batch[keys.WAYPOINTS])
        masked = dict(batch, **{keys.GOAL_MASK: torch.ones_like(batch[keys.GOAL_MASK])})
        preds = {}
        for suffix, obs in (("", batch), ("_masked", masked)):
            action = policy.predict(obs, num_steps=self.val_num_steps, noise=noise)
            preds[suffix] = policy.normalizer.unnormalize(action)  # (B, h, 3) metres
            errors = trajectory_errors(preds[suffix], batch[keys.WAYPOINTS], batch[keys.WAYPOINTS_MASK])
            for name, value in errors.items():
                self.log(f"val/{name}{suffix}", value.mean(), batch_size=b, sync_dist=True, prog_bar=name == "ade")
        if batch_idx == 0 and self.n_plot > 0:
            self._plot(batch, preds[""], preds["_masked"])

    def _plot(self, batch: dict[str, Tensor], pred: Tensor, pred_masked: Tensor) -> None:
        loggers = [lg for lg in self.loggers if hasattr(lg, "log_image") or hasattr(lg.experiment, "add_image")]
        if not loggers or not self.trainer.is_global_zero:
            return
        from viden.training.plots import figure_to_array, trajectory_figure

        n = min(self.n_plot, pred.shape[0])
        cpu = {k: batch[k][:n].detach().float().cpu().numpy() for k in (keys.WAYPOINTS, keys.GOAL, keys.GOAL_MASK)}
        img = figure_to_array(
            trajectory_figure(
                cpu[keys.WAYPOINTS], pred[:n].float().cpu().numpy(), pred_masked[:n].float().cpu().numpy(),
                cpu[keys.GOAL], cpu[keys.GOAL_MASK],
            )
        )  # fmt: skip
        for lg in loggers:
            if hasattr(lg, "log_image"):
                lg.log_image("val/trajectories", [img], step=self.global_step)
            else:
                lg.experiment.add_image("val/trajectories", img, self.global_step, dataformats="HWC")

    # ---- checkpoints ----

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["viden"] = checkpoint_meta(self.model_cfg, self.run_config, WEIGHTS_PREFIX, EMA_PREFIX)
