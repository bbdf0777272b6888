"""Offline metrics: predicted vs demonstrated trajectories on held-out demos.

For each window of the demos (cut exactly as in training, no augmentation) the policy predicts a
trajectory (seeded diffusion noise, the deployment number of DDIM steps), unnormalised at the dataset's
scale. Over the valid (unpadded) label steps of the first ``steps`` steps:

- ADE: mean distance between predicted and demonstrated waypoints (m),
- FDE: distance at the last valid step (m),
- heading error: mean absolute wrapped yaw difference (degrees).

Demos without targets (real imports without detections) still give these: the policy then runs with
the target unseen and the goal masked, as it would on the robot.

A ViDEN-M (a policy whose config has ``memory_inputs``) gets the windows' obstacle raster and search state,
computed from the demos' depth and odometry as its training windows compute them; the scores then also give the
ADE over the windows in search (``ade_searching``, ``searching`` of them: the person neither seen nor remembered).

Every policy's scores also single out the windows whose person is remembered beside the walker (``beside`` of them:
out of view, the memory token's target 1 m or more away and 60-120 degrees off the heading), with their ADE
(``ade_beside``) and their predicted and demonstrated path lengths (``path_beside_m``, ``label_path_beside_m``): the
state where a policy that turned away from a person who went behind something has to turn back.

Input ablations (``ablation=``, :data:`ABLATIONS`) score the same windows with one part of the observation
taken away, which shows what a policy relies on: a policy whose ADE does not change when its depth is
swapped for another window's, or mirrored, does not read the depth; a ViDEN-M whose ADE in search does not change
without its search point does not read that.

How far mirroring the depth *can* move the ADE depends on the labels: a window that goes straight has the same
label mirrored. The real-input run also scores its own plans mirrored left-right (``ade_plan_mirrored``): what
``depth_mirrored`` would give for a policy whose plan mirrors with its depth and ignores the (unmirrored) targets
and goal, the most that the depth's laterality can move this policy's ADE on these windows.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from viden import keys
from viden.data.datamodule import split_demos
from viden.data.dataset import DemoRef, WindowDataset
from viden.data.windows import WindowConfig
from viden.demofile.file import DemoFile
from viden.geometry import wrap_angle

log = logging.getLogger(__name__)


def _get(cfg: dict, path: str, default: Any) -> Any:
    node: Any = cfg
    for part in path.split("."):
        if not isinstance(node, dict) or node.get(part) is None:
            return default
        node = node[part]
    return node


def held_out_demos(config: dict, path: str | Path | None = None) -> tuple[list[Path], list[DemoRef] | None]:
    """The demo files and demos to score.

    Args:
        config: the checkpoint's run config (``data.path``, ``data.val_fraction``, ``data.seed`` or ``seed``).
        path: a demo file to score entirely; None = the run's validation demos (same split as training).

    Returns:
        (files, demos): demos as (file index, demo id), or None = every demo of ``files``.
    """
    if path is not None:
        return [Path(path)], None
    data_path = _get(config, "data.path", None)
    if data_path is None:
        raise ValueError("offline: the checkpoint's config has no data.path; give offline.path=<demos.h5>")
    files = [Path(p) for p in ([data_path] if isinstance(data_path, str) else data_path)]
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise FileNotFoundError(f"offline: the training demo file(s) {missing} are gone; give offline.path=<demos.h5>")
    demos, tasks = [], []
    for i, f in enumerate(files):
        with DemoFile(f) as df:
            demos += [(i, d) for d in df.demo_ids]
            tasks += [df.meta(d)["task"] for d in df.demo_ids]
    seed = int(_get(config, "data.seed", _get(config, "seed", 0)))
    _, val = split_demos(demos, tasks, float(_get(config, "data.val_fraction", 0.1)), seed)
    if not val:
        raise ValueError(f"offline: the run's split of {[str(f) for f in files]} has no validation demos")
    return files, val


ABLATIONS = (
    "depth_swapped",
    "depth_mirrored",
    "goal_masked",
    "no_targets",
    "context_frozen",
    "raster_cleared",
    "search_hidden",
)
"""Input ablations of :func:`ablate`."""
MEMORY_ABLATIONS = {"raster_cleared": (keys.SCAN_RASTER,), "search_hidden": (keys.SEARCH, keys.SEARCH_VALID)}
"""The ablations of ViDEN-M's memory inputs, and the inputs each needs."""


def ablate(obs: dict[str, torch.Tensor], name: str | None) -> dict[str, torch.Tensor]:
    """A batch of observations with one part taken away (a new dict; the tensors are not modified).

    Args:
        obs: :data:`viden.keys.OBSERVATION_KEYS` tensors of a batch.
        name: None (unchanged), or one of :data:`ABLATIONS`:
            ``depth_swapped``: every window gets the context and memory depth of the window half a batch away;
            ``depth_mirrored``: depth images flipped left-right (targets and goal unchanged);
            ``goal_masked``: the goal hidden;
            ``no_targets``: no per-frame detections and no memory;
            ``context_frozen``: every context frame (depth, target, seen) replaced by the current one, what a robot
            that has stood still sees: a policy that reads its own motion from the context slows down;
            ``raster_cleared``: ViDEN-M's obstacle raster empty (nothing remembered round the robot);
            ``search_hidden``: ViDEN-M's search state hidden (no search point), as a robot that has the person in
            view or remembered gets it.

    Raises:
        ValueError: an unknown name, or a memory ablation of observations without that input (a policy with the
            paper's inputs).
    """
    if name is None:
        return dict(obs)
    missing = [k for k in MEMORY_ABLATIONS.get(name, ()) if k not in obs]
    if missing:
        raise ValueError(
            f"offline: ablation {name!r} takes away {missing}, which these observations do not hold: it needs a "
            "ViDEN-M (a policy with memory_inputs)"
        )
    out = dict(obs)
    if name == "depth_swapped":
        shift = max(1, obs[keys.DEPTH].shape[0] // 2)
        for k in (keys.DEPTH, keys.MEMORY_DEPTH):
            out[k] = torch.roll(obs[k], shift, dims=0)
    elif name == "depth_mirrored":
        for k in (keys.DEPTH, keys.MEMORY_DEPTH):
            out[k] = torch.flip(obs[k], dims=[-1])
    elif name == "goal_masked":
        out[keys.GOAL_MASK] = torch.ones_like(obs[keys.GOAL_MASK])
        out[keys.GOAL] = torch.zeros_like(obs[keys.GOAL])
    elif name == "no_targets":
        for k in (keys.TARGET, keys.TARGET_SEEN, keys.MEMORY_VALID, keys.MEMORY_TARGET):
            out[k] = torch.zeros_like(obs[k])
    elif name == "context_frozen":
        for k in (keys.DEPTH, keys.TARGET, keys.TARGET_SEEN):
            out[k] = obs[k][:, -1:].expand_as(obs[k]).clone()
    elif name in MEMORY_ABLATIONS:
        for k in MEMORY_ABLATIONS[name]:
            out[k] = torch.zeros_like(obs[k])
    else:
        raise ValueError(f"offline: unknown ablation {name!r}; expected one of {list(ABLATIONS)}")
    return out


def path_length(points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B,) metres along each (B, h, 2+) path from the robot (the origin) through its valid steps (``mask`` (B, h))."""
    xy = torch.cat([torch.zeros_like(points[:, :1, :2]), points[..., :2]], dim=1)
    return (torch.linalg.norm(xy[:, 1:] - xy[:, :-1], dim=-1) * mask).sum(-1)


def trajectory_errors(pred: torch.Tensor, true: torch.Tensor, mask: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per-window errors.

    Args:
        pred: (B, h, 3) predicted (x, y, yaw). true: (B, h, 3) demonstrated. mask: (B, h) 1 = valid step.

    Returns:
        ``ade`` (B,) m, ``fde`` (B,) m, ``heading`` (B,) rad; windows without a valid step give NaN.
    """
    dist = torch.linalg.norm(pred[..., :2] - true[..., :2], dim=-1)  # (B, h)
    yaw = wrap_angle(pred[..., 2] - true[..., 2]).abs()  # (B, h)
    n = mask.sum(-1)
    last = (mask * torch.arange(1, mask.shape[-1] + 1)).argmax(-1)  # (B,) index of the last valid step
    nan = torch.full_like(n, float("nan"))
    ok = n > 0
    return {
        "ade": torch.where(ok, (dist * mask).sum(-1) / n.clamp_min(1), nan),
        "fde": torch.where(ok, dist.gather(-1, last[:, None])[:, 0], nan),
        "heading": torch.where(ok, (yaw * mask).sum(-1) / n.clamp_min(1), nan),
    }


@torch.inference_mode()
def offline_metrics(
    policy: nn.Module,
    config: dict,
    files: Sequence[Path],
    demos: Sequence[DemoRef] | None,
    steps: int | None = None,
    max_windows: int | None = 512,
    batch_size: int = 32,
    seed: int = 0,
    num_steps: int | None = None,
    ablation: str | None = None,
) -> dict[str, Any]:
    """ADE / FDE / heading error of ``policy`` on the windows of ``demos``.

    Args:
        policy: a policy with ``predict`` and ``normalizer`` (eval mode).
        config: the run config (window settings under ``data``; defaults otherwise).
        files, demos: see :func:`held_out_demos`.
        steps: score the first ``steps`` predicted steps (None = the whole horizon).
        max_windows: evenly spaced subsample of at most this many windows (None = all).
        batch_size: windows per forward pass.
        seed: of the diffusion noise.
        num_steps: DDIM steps (None = the policy's default, 5 for ViDEN).
        ablation: score with this part of the observation taken away (:func:`ablate`); None = the real inputs.

    Returns:
        ``{"windows", "demos", "ade", "fde", "heading_deg", "steps", "path_m", "label_path_m"}`` (means over windows;
        the last two the predicted and the demonstrated path lengths over the scored steps), and with the real
        inputs ``ade_plan_mirrored``: the ADE of the same plans mirrored left-right (see the module's docstring);
        for a ViDEN-M with a search state ``searching`` (windows in search) and ``ade_searching`` (their mean ADE,
        NaN without one); ``beside``, ``ade_beside``, ``path_beside_m`` and ``label_path_beside_m`` over the windows
        whose person is remembered beside the walker (see the module's docstring; NaN without one).
    """
    if ablation is not None and ablation not in ABLATIONS:
        raise ValueError(f"offline: unknown ablation {ablation!r}; expected one of {list(ABLATIONS)}")
    pc = policy.config
    window = WindowConfig(
        context=int(pc.context),
        spacing=int(_get(config, "data.spacing", 1)),
        horizon=int(pc.horizon),
        min_future=min(int(_get(config, "data.min_future", 8)), int(pc.horizon)),
        goal_lambda=float(_get(config, "data.goal_lambda", 2.5)),
        memory_max_age=_get(config, "data.memory_max_age", 10.0),
        target_gate_m=float(_get(config, "data.target_gate_m", 0.0) or 0.0),
    )
    ds = WindowDataset(
        files,
        demos,
        window,
        tuple(pc.image_size),
        float(_get(config, "data.max_depth", 10.0)),
        augment=None,
        deterministic=True,
        seed=seed,
        memory=getattr(pc, "memory_inputs", None),
        camera_height=float(_get(config, "data.near_camera_height", 0.4)),
    )
    if len(ds) == 0:
        raise ValueError(f"offline: no windows in {[str(f) for f in files]} (demos too short for the horizon?)")
    idx = np.arange(len(ds))
    if max_windows is not None and len(idx) > max_windows:
        idx = np.unique(np.linspace(0, len(ds) - 1, max_windows).round().astype(int))
    steps = int(pc.horizon) if steps is None else min(int(steps), int(pc.horizon))
    gen = torch.Generator().manual_seed(seed)
    errs: dict[str, list[torch.Tensor]] = {
        k: [] for k in ("ade", "fde", "heading", "ade_plan_mirrored", "path", "label_path")
    }
    searching: list[torch.Tensor] = []  # (B,) bool per batch: the window is in search (ViDEN-M's search state)
    beside: list[torch.Tensor] = []  # (B,) bool per batch: the person is remembered beside the walker
    mirror = torch.tensor([1.0, -1.0, -1.0])  # (x, y, yaw) -> (x, -y, -yaw)
    for start in range(0, len(idx), batch_size):
        items = [ds[int(i)] for i in idx[start : start + batch_size]]
        batch = {k: torch.stack([it[k] for it in items]) for k in items[0]}
        obs = ablate({k: batch[k] for k in (*keys.OBSERVATION_KEYS, *keys.MEMORY_KEYS) if k in batch}, ablation)
        if keys.SEARCH_VALID in batch:
            searching.append(batch[keys.SEARCH_VALID] > 0.5)
        beside.append(remembered_beside(batch))
        noise = torch.randn(len(items), int(pc.horizon), 4, generator=gen)
        pred = policy.normalizer.unnormalize(policy.predict(obs, num_steps=num_steps, noise=noise))
        true, mask = batch[keys.WAYPOINTS][:, :steps], batch[keys.WAYPOINTS_MASK][:, :steps]
        e = trajectory_errors(pred[:, :steps], true, mask)
        e["ade_plan_mirrored"] = trajectory_errors(pred[:, :steps] * mirror, true, mask)["ade"]
        e["path"], e["label_path"] = path_length(pred[:, :steps], mask), path_length(true, mask)
        for k, v in e.items():
            errs[k].append(v)
    cat = {k: torch.cat(v) for k, v in errs.items()}
    mean = {k: float(torch.nanmean(v)) for k, v in cat.items()}
    n_demos = len({ds.sample_ref(int(i))[0] for i in idx})
    log.info("offline: %d windows of %d demos: ADE %.3f m, FDE %.3f m", len(idx), n_demos, mean["ade"], mean["fde"])
    out = {
        "windows": len(idx),
        "demos": n_demos,
        "steps": steps,
        "ade": mean["ade"],
        "fde": mean["fde"],
        "heading_deg": math.degrees(mean["heading"]),
        "path_m": mean["path"],
        "label_path_m": mean["label_path"],
    }
    if ablation is None:
        out["ade_plan_mirrored"] = mean["ade_plan_mirrored"]
    if searching:
        mask = torch.cat(searching)
        out["searching"] = int(mask.sum())
        out["ade_searching"] = float(torch.nanmean(cat["ade"][mask])) if mask.any() else float("nan")
    side = torch.cat(beside)
    out["beside"] = int(side.sum())
    for name, key in (("ade_beside", "ade"), ("path_beside_m", "path"), ("label_path_beside_m", "label_path")):
        out[name] = float(torch.nanmean(cat[key][side])) if side.any() else float("nan")
    return out


def remembered_beside(batch: dict[str, torch.Tensor], near: float = 1.0) -> torch.Tensor:
    """(B,) bool: the window's person is out of view and remembered beside the walker: a memory older than the
    current frame whose target lies ``near`` metres or more away and 60-120 degrees off the heading."""
    target = batch[keys.MEMORY_TARGET]
    bearing = torch.atan2(target[:, 1], target[:, 0]).abs()
    held = (batch[keys.MEMORY_VALID] > 0.5) & (batch[keys.MEMORY_AGE] > 0)
    return held & (target.norm(dim=-1) >= near) & (bearing >= math.radians(60)) & (bearing <= math.radians(120))
