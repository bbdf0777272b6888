"""Self-describing policy checkpoints, loadable without Lightning or the training code.

A checkpoint is a ``torch.save`` dict of tensors, containers and primitives only (it loads with
``weights_only=True``) holding at least:

    state_dict: flat weights; the policy's under ``viden.weights_prefix``, its EMA copy under
        ``viden.ema_prefix`` (the normaliser's buffers are part of the policy's state dict).
    viden: {"format": 1, "model_cfg": <Hydra config of the policy, with _target_>,
            "config": <the whole resolved run config, or {}>, "weights_prefix": str, "ema_prefix": str | None}

A training run's config also holds ``trained_on`` (``viden.training.record``): its demo files' names, sha256,
frame rate and camera, the context spacing, viden's version and git commit.

Lightning checkpoints written by ``viden.training`` have this shape (plus the trainer's own state);
``save_policy`` writes the same from a bare policy.

A checkpoint may come from anyone: :func:`read_checkpoint` turns every way a file can be wrong (missing,
a folder, empty, truncated, another format, entries missing) into one :class:`CheckpointError` naming the
file and the entry, and :func:`load_policy` builds only the viden policy classes of
``viden.trusted.POLICIES`` (a ``model_cfg`` naming anything else is refused before it is imported).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from hydra.errors import InstantiationException
from torch import nn

from viden.trusted import POLICIES, UntrustedConfigError, check_size, instantiate_trusted

FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint file cannot be used; the message names the file, the entry and what was expected."""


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


def read_checkpoint(ckpt_path: str | Path, map_location: str = "cpu") -> tuple[dict[str, Any], dict[str, Any]]:
    """Reads a checkpoint file (tensors and containers only) and checks its ``viden`` entry.

    Args:
        ckpt_path: a checkpoint written by training (``last.ckpt``, best) or ``save_policy``.
        map_location: device the tensors are loaded to.

    Returns:
        (checkpoint, meta): the whole ``torch.load`` dict and its ``viden`` entry, whose ``model_cfg`` is a
        dict with a ``_target_`` (not yet checked against the allowlist) and ``config`` a dict.

    Raises:
        CheckpointError: naming the file and what is wrong with it.
    """
    path = Path(ckpt_path)
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint file")
    if path.is_dir():
        raise CheckpointError(f"{path}: is a folder, expected a checkpoint file such as <run>/checkpoints/last.ckpt")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: is empty (0 bytes), expected a checkpoint written by training or save_policy")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # torch / pickle / zip report a damaged or foreign file in many ways
        raise CheckpointError(
            f"{path}: not a readable torch checkpoint of tensors and containers (truncated, corrupt or another "
            f"format?): {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
        ) from e
    meta = ckpt.get("viden") if isinstance(ckpt, dict) else None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else None
        raise CheckpointError(
            f"{path}: not a viden checkpoint: entry 'viden' with format {FORMAT} expected, found format {found!r}"
        )
    for name in ("model_cfg", "config"):  # pickled containers can share references: bounded before any walk
        try:
            check_size(meta.get(name), str(path), f"viden.{name}")
        except UntrustedConfigError as e:
            raise CheckpointError(str(e)) from e
    model_cfg = meta.get("model_cfg")
    if not isinstance(model_cfg, dict) or not isinstance(model_cfg.get("_target_"), str):
        raise CheckpointError(f"{path}: viden.model_cfg = {model_cfg!r}, expected the policy's config with a _target_")
    if not isinstance(meta.get("config", {}), dict):
        raise CheckpointError(f"{path}: viden.config = {meta.get('config')!r}, expected the run config (a dict)")
    if not isinstance(meta.get("weights_prefix"), str) or not isinstance(ckpt.get("state_dict"), dict):
        raise CheckpointError(f"{path}: 'state_dict' and viden.weights_prefix missing, expected the policy's weights")
    return ckpt, meta


def checkpoint_model_cfg(ckpt_path: str | Path) -> dict[str, Any]:
    """The Hydra config of the policy a checkpoint holds (with the defaults of when it was written), unchecked.

    Raises:
        CheckpointError: the file is not a usable viden checkpoint (see :func:`read_checkpoint`).
    """
    return checkpoint_configs(ckpt_path)[0]


def checkpoint_configs(ckpt_path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(model config, run config) a checkpoint holds: the policy's Hydra config (with the defaults of when it was
    written), unchecked, and the resolved run config (``{}`` when unknown).

    Raises:
        CheckpointError: the file is not a usable viden checkpoint (see :func:`read_checkpoint`).
    """
    meta = read_checkpoint(ckpt_path)[1]
    return _with_old_defaults(meta["model_cfg"]), meta.get("config") or {}


def load_policy(ckpt_path: str | Path, ema: bool = True, map_location: str = "cpu") -> tuple[nn.Module, dict]:
    """Rebuilds a policy from a checkpoint, in eval mode.

    Args:
        ckpt_path: a checkpoint written by training (``last.ckpt``, best) or ``save_policy``.
        ema: load the EMA weights when the checkpoint has them (the ones meant for evaluation and deployment).
        map_location: device the tensors are loaded to.

    Returns:
        (policy, config): the ``nn.Module`` and the run's resolved config as a plain dict
        (``{}`` when unknown); ``config["model"]`` is the policy's Hydra config where known.

    Raises:
        CheckpointError: the file is not a usable viden checkpoint (see :func:`read_checkpoint`), or its
            weights do not fit its model config.
        viden.trusted.UntrustedConfigError: its model config names a class outside ``viden.trusted.POLICIES``.
    """
    ckpt_path = Path(ckpt_path)
    ckpt, meta = read_checkpoint(ckpt_path, map_location)
    model_cfg = _with_old_defaults(meta["model_cfg"])
    try:
        policy = instantiate_trusted(model_cfg, POLICIES, str(ckpt_path), "viden.model_cfg")
    except InstantiationException as e:  # a bad field of an allowed class
        raise CheckpointError(f"{ckpt_path}: viden.model_cfg does not build its policy: {e}") from e
    prefix = meta["ema_prefix"] if ema and meta.get("ema_prefix") else meta["weights_prefix"]
    state = {k[len(prefix) :]: v for k, v in ckpt["state_dict"].items() if k.startswith(prefix)}
    if not state:
        raise CheckpointError(f"{ckpt_path}: no weights under the prefix {prefix!r} in state_dict")
    try:
        policy.load_state_dict(state)
    except RuntimeError as e:
        raise CheckpointError(f"{ckpt_path}: the weights do not fit viden.model_cfg: {e}") from e
    return policy.eval(), meta.get("config") or {}
