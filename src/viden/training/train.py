"""``train(cfg)``: the whole training run from a composed Hydra config (lightning-hydra-template style).

The config groups used: ``data`` (a LightningDataModule), ``model`` (the policy), ``module``
(``PolicyModule`` partial with its optimizer / scheduler partials and EMA settings), ``trainer``,
``callbacks`` and ``logger`` (dicts of name -> object config; either may be empty), plus ``seed``,
``checkpoint`` (resume a run from its checkpoint, e.g. ``<run>/checkpoints/last.ckpt``: same config,
continues the step count, optimizer and schedule) and the optional ``finetune.checkpoint`` (start a
new run from another run's EMA weights *and its normaliser*, so that the actions keep their scale;
used by ``experiment=finetune_indoor``). A run never writes a checkpoint behind one already in its
checkpoint folder (``viden.training.callbacks.refuse_rollback``). A run ends with one summary line, logged and
printed: its folder, its best and last checkpoints and the best ``val/ade`` (:func:`run_summary`).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import lightning as L
from hydra.utils import instantiate
from lightning.pytorch.callbacks import LearningRateMonitor
from omegaconf import DictConfig, OmegaConf

from viden.models.io import load_policy
from viden.runfolder import removes_empty_run_on_failure
from viden.training.callbacks import last_checkpoints, refuse_rollback
from viden.training.config_types import check_types

log = logging.getLogger(__name__)


def _instantiate_dict(cfg: DictConfig | None) -> list[Any]:
    """Builds every ``_target_`` value of a name -> config mapping (None / empty -> [])."""
    if not cfg:
        return []
    return [instantiate(c, _convert_="all") for c in cfg.values() if c is not None and "_target_" in c]


def run_summary(run: str | Path, best: str | Path | None, last: str | Path | None, best_val_ade: float | None) -> str:
    """The line a training run ends with: its folder, best and last checkpoints and best validation ADE.

    Args:
        run: the run folder (``paths.output_dir``).
        best: the best checkpoint by ``val/ade`` (None: none was written, e.g. without validation).
        last: the last checkpoint (None: none was written).
        best_val_ade: the best checkpoint's ``val/ade``, metres (None: unknown).
    """
    ade = "-" if best_val_ade is None else f"{best_val_ade:.4f} m"
    return (
        f"train finished: run folder {run}, best checkpoint {best or '-'} (val/ade {ade}), "
        f"last checkpoint {last or '-'}"
    )


@removes_empty_run_on_failure
def train(cfg: DictConfig) -> tuple[dict[str, float], dict[str, Any]]:
    """Trains a policy; returns (metrics, objects).

    Args:
        cfg: the composed ``conf/train.yaml``.

    Returns:
        metrics: the trainer's last logged metrics as floats (``val/ade``, ``train/loss``, ...), plus
            ``best_val_ade`` when a best checkpoint exists.
        objects: {"cfg", "datamodule", "policy", "module", "trainer", "callbacks", "loggers", "best_ckpt",
            "last_ckpt", "summary"}: the checkpoints' paths as strings (None when not written) and the run's
            summary line (:func:`run_summary`), which is also logged and printed.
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
    init_ckpt = OmegaConf.select(cfg, "finetune.checkpoint")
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
    refuse_rollback(callbacks, cfg.get("checkpoint"))

    trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.get("checkpoint"))

    metrics = {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1}
    objects: dict[str, Any] = dict(
        cfg=cfg, datamodule=datamodule, policy=policy, module=module, trainer=trainer, callbacks=callbacks,
        loggers=loggers,
    )  # fmt: skip
    ckpt = trainer.checkpoint_callback
    objects["best_ckpt"] = (ckpt.best_model_path or None) if ckpt is not None else None
    if ckpt is not None and ckpt.best_model_score is not None:
        metrics["best_val_ade"] = float(ckpt.best_model_score)
    last = [p for p in last_checkpoints(callbacks) if p.is_file()]
    objects["last_ckpt"] = str(last[0]) if last else None
    run = OmegaConf.select(cfg, "paths.output_dir", throw_on_resolution_failure=False) or trainer.default_root_dir
    objects["summary"] = run_summary(run, objects["best_ckpt"], objects["last_ckpt"], metrics.get("best_val_ade"))
    log.info("%s", objects["summary"])
    print(objects["summary"])  # the run's outcome, for people at the terminal
    return metrics, objects
