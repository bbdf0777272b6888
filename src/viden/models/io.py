"""Self-describing policy checkpoints, loadable without Lightning or the training code.

A checkpoint is a ``torch.save`` dict of tensors, containers and primitives only (it loads with
``weights_only=True``) holding at least:

    state_dict: flat weights; the policy's under ``viden.weights_prefix``, its EMA copy under
        ``viden.ema_prefix`` (the normaliser's buffers are part of the policy's state dict).
    viden: {"format": 1, "model_cfg": <Hydra config of the policy, with _target_>,
            "config": <the whole resolved run config, or {}>, "weights_prefix": str, "ema_prefix": str | None}

Lightning checkpoints written by ``viden.training`` have this shape (plus the trainer's own state);
``save_policy`` writes the same from a bare policy.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from hydra.utils import instantiate
from torch import nn

FORMAT = 1


def checkpoint_meta(
    model_cfg: dict[str, Any], config: dict[str, Any] | None, weights_prefix: str, ema_prefix: str | None
) -> dict[str, Any]:
    """The ``viden`` entry of a checkpoint (plain containers only)."""
    return {
        "format": FORMAT,
        "model_cfg": model_cfg,
        "config": config or {},
        "weights_prefix": weights_prefix,
        "ema_prefix": ema_prefix,
    }


def save_policy(path: str | Path, policy: nn.Module, model_cfg: dict[str, Any], config: dict | None = None) -> Path:
    """Writes a bare policy as a self-describing checkpoint (no EMA copy) and returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {f"policy.{k}": v.detach().cpu() for k, v in policy.state_dict().items()}
    torch.save({"state_dict": state, "viden": checkpoint_meta(model_cfg, config, "policy.", None)}, path)
    return path


def _with_old_defaults(model_cfg: dict[str, Any]) -> dict[str, Any]:
    """The model config with the defaults of when it was written, where a default has changed since.

    ViDEN's U-Net kernel became 3 (NoMaD's) on 2026-12-12; the model configs written before that have no
    ``unet_kernel`` field and weights of kernel 5.
    """
    inner = model_cfg.get("config")
    if str(model_cfg.get("_target_", "")).endswith(".ViDEN") and isinstance(inner, dict) and "unet_kernel" not in inner:
        return {**model_cfg, "config": {**inner, "unet_kernel": 5}}
    return model_cfg


def load_policy(ckpt_path: str | Path, ema: bool = True, map_location: str = "cpu") -> tuple[nn.Module, dict]:
    """Rebuilds a policy from a checkpoint, in eval mode.

    Args:
        ckpt_path: a checkpoint written by training (``last.ckpt``, best) or ``save_policy``.
        ema: load the EMA weights when the checkpoint has them (the ones meant for evaluation and deployment).
        map_location: device the tensors are loaded to.

    Returns:
        (policy, config): the ``nn.Module`` and the run's resolved config as a plain dict
        (``{}`` when unknown); ``config["model"]`` is the policy's Hydra config where known.
    """
    ckpt_path = Path(ckpt_path)
    ckpt = torch.load(ckpt_path, map_location=map_location, weights_only=True)
    meta = ckpt.get("viden") if isinstance(ckpt, dict) else None
    if not meta or meta.get("format") != FORMAT:
        raise ValueError(f"{ckpt_path}: not a viden checkpoint (expected a 'viden' entry with format {FORMAT})")
    policy = instantiate(_with_old_defaults(meta["model_cfg"]), _convert_="all")
    prefix = meta["ema_prefix"] if ema and meta.get("ema_prefix") else meta["weights_prefix"]
    state = {k[len(prefix) :]: v for k, v in ckpt["state_dict"].items() if k.startswith(prefix)}
    if not state:
        raise ValueError(f"{ckpt_path}: no weights under the prefix {prefix!r} in state_dict")
    policy.load_state_dict(state)
    return policy.eval(), meta["config"]
