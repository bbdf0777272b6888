"""``train(cfg)``: the whole training run from a composed Hydra config (lightning-hydra-template style).

The config groups used: ``data`` (a LightningDataModule), ``model`` (the policy), ``module``
(``PolicyModule`` partial with its optimizer / scheduler partials and EMA settings), ``trainer``,
``callbacks`` and ``logger`` (dicts of name -> object config; either may be empty), plus ``seed``,
``checkpoint`` (resume a run from its checkpoint, e.g. ``<run>/checkpoints/last.ckpt``: same config,
continues the step count, optimizer and schedule) and the optional ``finetune`` block (``experiment=finetune``:
a new run from another run's EMA weights *and its normaliser*, so that the actions keep their scale, with that
run's model and windows; ``viden.training.finetune``). A run never writes a checkpoint behind one already in its
checkpoint folder (``viden.training.callbacks.refuse_rollback``). A run ends with one summary line, logged and
printed: its folder, its best and last checkpoints and the best ``val/ade`` (:func:`run_summary`).

Every run keeps ``run.json`` in its folder: the key of its configuration (``viden.runfolder.config_key``), the
code that ran it, and, once it has ended, its metrics and checkpoints. With ``resume=true`` a run whose folder
already holds the finished run of the same configuration does nothing, and one that was killed continues from its
``checkpoints/last.ckpt``: a sweep with a fixed folder (``hydra.sweep.dir``) started again with the same command
skips the trainings that are done (``docs/training.md#resumable-sweeps``).

With several processes (``trainer=ddp``) every rank runs ``train(cfg)``; only rank 0 writes ``run.json`` and prints
the summary line (``viden.training.distributed``).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import lightning as L
from hydra.utils import instantiate
from lightning.pytorch.callbacks import LearningRateMonitor
from omegaconf import DictConfig, OmegaConf

from viden.errors import ConfigError
from viden.models.io import CheckpointError, checkpoint_model_cfg, load_policy
from viden.runfolder import code_version, config_key, removes_empty_run_on_failure, write_json
from viden.training.callbacks import last_checkpoints, refuse_rollback
from viden.training.config_types import check_types
from viden.training.distributed import is_rank_zero, refuse_relaunch_in_sweep, trainer_overrides
from viden.training.finetune import prepare_finetune
from viden.training.record import finetune_record

log = logging.getLogger(__name__)

RUN_RECORD = "run.json"
_NOT_KEYED = ("hydra", "checkpoint", "resume", "callbacks", "logger")  # how a run is started and watched


def run_key(config: dict[str, Any]) -> str:
    """The key of a training configuration: the resolved config without what starts and watches a run
    (``hydra``, ``checkpoint``, ``resume``, ``callbacks``, ``logger``)."""
    return config_key({k: v for k, v in config.items() if k not in _NOT_KEYED})


def resume_point(folder: Path, key: str) -> tuple[str | None, dict[str, Any] | None]:
    """What ``resume=true`` does in a run folder: (checkpoint to continue from or None, finished record or None).

    Raises:
        ValueError: the folder's ``run.json`` belongs to another configuration, or the folder holds a
            ``last.ckpt`` without a ``run.json`` (its configuration is unknown).
    """
    record_path, last = folder / RUN_RECORD, folder / "checkpoints" / "last.ckpt"
    if record_path.is_file():
        try:
            record = json.loads(record_path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ConfigError(f"{record_path}: not a run record ({e}); remove it or give the run another folder") from e
        if record.get("key") != key:
            raise ConfigError(
                f"{record_path}: field 'key' is {record.get('key')!r}, but this run's configuration has key {key!r}: "
                "the folder holds another run, and resume=true continues only the same one; give this run another "
                "folder (hydra.run.dir, hydra.sweep.dir) or remove that one"
            )
        if record.get("finished"):
            return None, record
    elif last.is_file():
        raise ConfigError(
            f"{folder}: holds {last.name} but no {RUN_RECORD}, so what it was trained with is unknown; "
            f"continue it with checkpoint={last} (without resume=true) or give this run another folder"
        )
    return (str(last) if last.is_file() else None), None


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


def _start(cfg: DictConfig) -> tuple[dict[str, Any], str, str | None, str | None, dict[str, Any] | None]:
    """Where a run starts: (resolved config, its key, run folder, checkpoint to continue from, finished record).

    Raises:
        ConfigError: ``checkpoint=`` and ``resume=true`` both given, or ``resume=true`` without a run folder, or
            the run folder holds another configuration's run (:func:`resume_point`).
    """
    config = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False)
    config.pop("hydra", None)
    key = run_key(config)
    out = OmegaConf.select(cfg, "paths.output_dir", throw_on_resolution_failure=False)
    resume_from, finished = cfg.get("checkpoint"), None
    if cfg.get("resume"):
        if resume_from:
            raise ConfigError("train: give checkpoint=<ckpt> or resume=true, not both (resume=true finds last.ckpt)")
        if not out:
            raise ConfigError("train: resume=true needs paths.output_dir, the run folder to continue")
        resume_from, finished = resume_point(Path(out), key)
    return config, key, out, (str(resume_from) if resume_from else None), finished


def check_run_folder(cfg: DictConfig) -> None:
    """What :func:`train` refuses about its run folder, checked before Hydra writes its files there (the apps'
    ``RunFolderGuard`` calls it): another configuration's run with ``resume=true``, and a ``last.ckpt`` of a
    later step than this run starts from (``viden.training.callbacks.refuse_rollback``). A folder that does not
    exist yet passes.

    Raises:
        ConfigError, CheckpointError: naming the folder or checkpoint, as :func:`train` would.
    """
    out = OmegaConf.select(cfg, "paths.output_dir", throw_on_resolution_failure=False)
    prepare_finetune(cfg)  # before the key: a fine-tune's model and windows are its checkpoint's
    if not out or not Path(out).is_dir():
        return
    _, _, _, resume_from, finished = _start(cfg)
    if finished is None:
        refuse_rollback(_instantiate_dict(cfg.get("callbacks")), resume_from)


def _difference(a: Any, b: Any, where: str = "") -> tuple[str, Any, Any] | None:
    """The first (key path, value in a, value in b) where two plain configs differ, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            found = _difference(a.get(k), b.get(k), f"{where}.{k}" if where else str(k))
            if found:
                return found
        return None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and len(a) == len(b):
        return next((d for i, (x, y) in enumerate(zip(a, b)) if (d := _difference(x, y, f"{where}[{i}]"))), None)
    return None if a == b else (where, a, b)


def check_same_model(ckpt: str | Path, model_cfg: dict[str, Any]) -> None:
    """Raises :class:`CheckpointError` naming the checkpoint when it holds another model than ``model_cfg``
    (a resumed run continues the same model: its weights and optimizer state fit only that one)."""
    stored = checkpoint_model_cfg(ckpt)
    found = _difference(stored, model_cfg)
    if found:
        field, theirs, ours = found
        raise CheckpointError(
            f"{ckpt}: holds another model than this run builds: model.{field} is {theirs!r} in the checkpoint and "
            f"{ours!r} here; resume with the model= and size settings it was trained with, or start a new run "
            "(finetune.checkpoint= starts one from its weights)"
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
    prepare_finetune(cfg)
    config, key, out, resume_from, finished = _start(cfg)
    if cfg.get("resume"):
        if finished is not None:
            summary = f"train: {out} already holds this run, finished: nothing to do. {finished.get('summary', '')}"
            log.info("%s", summary)
            if is_rank_zero():
                print(summary)
            metrics = {k: float(v) for k, v in (finished.get("metrics") or {}).items()}
            objects = {k: finished.get(k) for k in ("best_ckpt", "last_ckpt", "summary")}
            return metrics, dict(objects, cfg=cfg, skipped=True)
        if resume_from:
            log.info("resume=true: continuing the run in %s from %s", out, resume_from)
    if cfg.get("seed") is not None:
        L.seed_everything(cfg.seed, workers=True)
    for group in ("data", "model", "module", "trainer"):  # a bad override names its key before anything runs
        check_types(config.get(group), group)
    model_cfg = OmegaConf.to_container(cfg.model, resolve=True)
    if resume_from:
        check_same_model(resume_from, model_cfg)

    log.info("data: %s", cfg.data.get("_target_"))
    datamodule: L.LightningDataModule = instantiate(cfg.data, _convert_="all")
    policy = instantiate(cfg.model, _convert_="all")
    n_params = sum(p.numel() for p in policy.parameters())
    log.info("policy: %s, %.2f M parameters", type(policy).__name__, n_params / 1e6)
    init_ckpt = OmegaConf.select(cfg, "finetune.checkpoint")
    if init_ckpt:
        pretrained, parent = load_policy(init_ckpt, ema=True)
        policy.load_state_dict(pretrained.state_dict())  # weights and normaliser
        config["finetuned_from"] = finetune_record(init_ckpt, parent)  # checked against the new demos in setup
        log.info("fine-tuning from %s (its normaliser is kept)", init_ckpt)
    module_factory = instantiate(cfg.module, _convert_="all")
    refit = bool(OmegaConf.select(cfg, "finetune.refit_normalizer", default=False))
    extra = {"adopt_normalizer": refit} if init_ckpt else {}  # a fine-tune keeps the start's, unless told to refit
    if init_ckpt and refit:
        log.info("finetune.refit_normalizer: the action normaliser is fitted again on the new demos")
    module = module_factory(policy=policy, config=config, model_cfg=model_cfg, **extra)

    loggers = _instantiate_dict(cfg.get("logger"))
    callbacks = _instantiate_dict(cfg.get("callbacks"))
    if not loggers:  # LearningRateMonitor refuses to run without a logger
        callbacks = [c for c in callbacks if not isinstance(c, LearningRateMonitor)]
    overrides = trainer_overrides(cfg.trainer)
    trainer: L.Trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False, **overrides)
    refuse_relaunch_in_sweep(trainer)
    refuse_rollback(callbacks, resume_from)
    record = {"key": key, "code": code_version(), "started": time.strftime("%Y-%m-%dT%H:%M:%S"), "finished": False}
    if out and is_rank_zero():  # one writer; the other ranks of a DDP run only read it (resume=true)
        write_json(Path(out) / RUN_RECORD, record)

    trainer.fit(module, datamodule=datamodule, ckpt_path=resume_from)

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
    if out and not trainer.interrupted and trainer.is_global_zero:
        record.update(
            finished=True, metrics=metrics, best_ckpt=objects["best_ckpt"], last_ckpt=objects["last_ckpt"],
            summary=objects["summary"],
        )  # fmt: skip
        write_json(Path(out) / RUN_RECORD, record)
    log.info("%s", objects["summary"])
    if trainer.is_global_zero:
        print(objects["summary"])  # the run's outcome, for people at the terminal
    return metrics, objects
