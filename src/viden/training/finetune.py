"""Fine-tuning: a new run that starts from a trained checkpoint and trains it on new demos.

``python train.py experiment=finetune checkpoint=<run>/checkpoints/last.ckpt data.path=<new demos.h5>`` (sim:
``data.synth.env=indoor data.synth.n_demos=N`` instead of ``data.path``). A config with a ``finetune`` block is a
fine-tune; :func:`prepare_finetune` turns it into the run it stands for before anything is built or keyed:

- **The start**: ``checkpoint=`` (or ``finetune.checkpoint=``) names the checkpoint whose EMA weights and normaliser
  the run starts from (``viden.training.train``); it is moved to ``finetune.checkpoint``, so ``checkpoint=`` does
  not resume it. A killed fine-tune continues with ``resume=true`` in its own folder.
- **The model and windows are the checkpoint's**: ``model`` becomes the checkpoint's model config (``model=`` is
  not read), and the window settings its weights were trained with (:data:`WINDOW_FIELDS`: context, spacing,
  horizon, image size, ViDEN-M's memory inputs, ...) are taken from its run config.
- **Replay**: ``finetune.replay`` > 0 draws that share of the training windows from the demo files the checkpoint
  was trained on (its ``data.path``), beside the new demos (``data.replay`` / ``data.replay_share`` of
  :class:`viden.data.datamodule.DemoDataModule`). Validation stays on the new demos.
- **A demo file named by the user is never written**: with ``data=sim`` (the default), a ``data.path=`` given on the
  command line turns the synthesizer off for that file.

The run records what it was fine-tuned from (``config["finetuned_from"]``, ``viden.training.record``), and new demos
of another frame rate, camera or camera height than the checkpoint's are refused before any step is trained
(``viden.training.record.check_finetune_data``, which also warns about a replayed file whose bytes changed).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict

from viden.errors import ConfigError
from viden.models.io import checkpoint_configs

log = logging.getLogger(__name__)

# The data settings a checkpoint's weights were trained with: a fine-tune takes them from its run config.
WINDOW_FIELDS = (
    "image_size", "context", "spacing", "horizon", "min_future", "goal_lambda", "memory_max_age", "target_gate_m",
    "max_depth", "memory",
)  # fmt: skip


def is_finetune(cfg: DictConfig) -> bool:
    """Whether the config is a fine-tune (it has a ``finetune`` block, as ``experiment=finetune`` gives)."""
    return OmegaConf.select(cfg, "finetune") is not None


def _start_checkpoint(cfg: DictConfig) -> str:
    named, given = OmegaConf.select(cfg, "finetune.checkpoint"), cfg.get("checkpoint")
    if named and given and str(named) != str(given):
        raise ConfigError(
            f"finetune: checkpoint={given} and finetune.checkpoint={named} both name the checkpoint to start from; "
            "give one (a killed fine-tune continues with resume=true in its folder)"
        )
    start = named or given
    if not start:
        raise ConfigError(
            "finetune: no checkpoint to start from: give checkpoint=<run>/checkpoints/last.ckpt (the model to "
            "fine-tune)"
        )
    return str(start)


def replay_files(parent: dict[str, Any], checkpoint: str) -> list[str]:
    """The demo files the checkpoint was trained on, checked to exist: its run config's ``data.path`` and, for a
    fine-tuned checkpoint, the files it replayed (``data.replay`` when its ``data.replay_share`` > 0), so that a
    fine-tune of a fine-tune (a second round of ``experiment=dagger``) replays everything its start learned from.

    Raises:
        ConfigError: the checkpoint records no demo files, or one of them is not where it was.
    """
    data = parent.get("data") or {}
    path = data.get("path")
    if not path:
        raise ConfigError(
            f"finetune: finetune.replay needs the demo files {checkpoint} was trained on, and its config records no "
            "data.path; set finetune.replay=0"
        )
    paths = {str(p): "its data.path" for p in ([path] if isinstance(path, str) else path)}
    if float(data.get("replay_share") or 0.0) > 0:
        for p in data.get("replay") or []:
            paths.setdefault(str(p), "which it replayed")
    for p, origin in paths.items():
        if not Path(p).is_file():
            raise ConfigError(
                f"finetune: finetune.replay replays the demo files {checkpoint} was trained on, and {p} ({origin}) "
                "is not there; run from the folder it was trained in, put the file back, or set finetune.replay=0"
            )
    return list(paths)


def prepare_finetune(cfg: DictConfig) -> None:
    """Turns a fine-tune config into the run it stands for, in place (see the module's docstring); a config
    without a ``finetune`` block is left as it is.

    Raises:
        ConfigError: no checkpoint to start from, two different ones, ``finetune.replay`` not a number in [0, 1)
            or its files missing.
        viden.models.io.CheckpointError: the checkpoint cannot be read.
    """
    if not is_finetune(cfg):
        return
    start = _start_checkpoint(cfg)
    model_cfg, parent = checkpoint_configs(start)
    user_path = not OmegaConf.is_interpolation(cfg.data, "path") if "path" in cfg.data else False
    with open_dict(cfg):
        cfg.finetune.checkpoint = start
        cfg.checkpoint = None
        cfg.model = OmegaConf.create(model_cfg)
        if parent.get("model_name"):
            cfg.model_name = parent["model_name"]
        data, parent_data = OmegaConf.to_container(cfg.data, resolve=True), parent.get("data") or {}
        for name in WINDOW_FIELDS:
            if name in parent_data and data.get(name) != parent_data[name]:
                log.info("finetune: data.%s = %s, as %s was trained with", name, parent_data[name], start)
                cfg.data[name] = parent_data[name]
        if user_path and cfg.data.get("synthesize"):
            log.info("finetune: data.path=%s was given: it is read as it is, never synthesized", cfg.data.path)
            cfg.data.synthesize = False
        try:
            share = float(cfg.finetune.get("replay") or 0.0)
        except (TypeError, ValueError):
            share = float("nan")  # refused below, naming the value as given
        if not 0.0 <= share < 1.0:
            given = cfg.finetune.get("replay")
            raise ConfigError(f"finetune: finetune.replay is {given}, expected a share of the windows in [0, 1)")
        if share > 0:
            cfg.data.replay = replay_files(parent, start)
            cfg.data.replay_share = share
