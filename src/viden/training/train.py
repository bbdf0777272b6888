"""``train(cfg)``: the whole training run from a composed Hydra config (lightning-hydra-template style).

The config groups used: ``data`` (a LightningDataModule), ``model`` (the policy), ``module``
(``PolicyModule`` partial with its optimizer / scheduler partials and EMA settings), ``trainer``,
``callbacks`` and ``logger`` (dicts of name -> object config; either may be empty), plus ``seed``,
``ckpt_path`` (resume a run from its checkpoint, e.g. ``<run>/checkpoints/last.ckpt``: same config,
continues the step count, optimizer and schedule) and the optional ``finetune.init_ckpt`` (start a
new run from another run's EMA weights *and its normaliser*, so that the actions keep their scale;
used by ``experiment=finetune_indoor``). A run never writes a checkpoint behind one already in its
checkpoint folder (``viden.training.callbacks.refuse_rollback``).
"""

from __future__ import annotations

import logging
from typing import Any

import lightning as L
from hydra.utils import instantiate
from lightning.pytorch.callbacks import LearningRateMonitor
from omegaconf import DictConfig, OmegaConf

from viden.models.io import load_policy
from viden.training.callbacks import refuse_rollback
from viden.training.config_types import check_types

log = logging.getLogger(__name__)


def _instantiate_dict(cfg: DictConfig | None) -> list[Any]:
    """Builds every ``_target_`` value of a name -> config mapping (None / empty -> [])."""
    if not cfg:
        return []
    return [instantiate(c, _convert_="all") for c in cfg.values() if c is not None and "_target_" in c]


def train(cfg: DictConfig) -> tuple[dict[str, float], dict[str, Any]]:
    """Trains a policy; returns (metrics, objects).

    Args:
        cfg: the composed ``conf/train.yaml``.

    Returns:
        metrics: the trainer's last logged metrics as floats (``val/ade``, ``train/loss``, ...), plus
            ``best_val_ade`` and the paths of the best and last checkpoints when they exist (as strings
            under ``objects``).
        objects: {"cfg", "datamodule", "policy", "module", "trainer", "callbacks", "loggers"}.
    """
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    config = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False)
    config.pop("hydra", None)
    for group in ("data", "model", "module", "trainer"):  # a bad override names its key before anything runs
        check_types(config.get(group), group)
    model_cfg = OmegaConf.to_container(cfg.model, resolve=True)

    log.info("data: %s", cfg.data.get("_target_"))
    datamodule: L.LightningDataModule = instantiate(cfg.data, _convert_="all")
    policy = instantiate(cfg.model, _convert_="all")
    n_params = sum(p.numel() for p in policy.parameters())
    log.info("policy: %s, %.2f M parameters", type(policy).__name__, n_params / 1e6)
    init_ckpt = OmegaConf.select(cfg, "finetune.init_ckpt")
    if init_ckpt:
        pretrained, _ = load_policy(init_ckpt, ema=True)
        policy.load_state_dict(pretrained.state_dict())  # weights and normaliser
        log.info("fine-tuning from %s (its normaliser is kept)", init_ckpt)
    module_factory = instantiate(cfg.module, _convert_="all")
    extra = {"adopt_normalizer": False} if init_ckpt else {}
    module = module_factory(policy=policy, config=config, model_cfg=model_cfg, **extra)

    loggers = _instantiate_dict(cfg.get("logger"))
    callbacks = _instantiate_dict(cfg.get("callbacks"))
    if not loggers:  # LearningRateMonitor refuses to run without a logger
        callbacks = [c for c in callbacks if not isinstance(c, LearningRateMonitor)]
    trainer: L.Trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False)
    refuse_rollback(callbacks, cfg.get("ckpt_path"))

    trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))

    metrics = {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1}
    objects: dict[str, Any] = dict(
        cfg=cfg, datamodule=datamodule, policy=policy, module=module, trainer=trainer, callbacks=callbacks,
        loggers=loggers,
    )  # fmt: skip
    ckpt = trainer.checkpoint_callback
    if ckpt is not None:
        objects["best_ckpt"] = ckpt.best_model_path or None
        if ckpt.best_model_score is not None:
            metrics["best_val_ade"] = float(ckpt.best_model_score)
    return metrics, objects
