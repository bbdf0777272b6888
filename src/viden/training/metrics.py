"""Offline trajectory metrics in metres / radians, per sample, over the valid label steps."""

from __future__ import annotations

import torch
from torch import Tensor

from viden.geometry import wrap_angle


def trajectory_errors(pred: Tensor, label: Tensor, mask: Tensor) -> dict[str, Tensor]:
    """ADE, FDE and final heading error of predicted against label trajectories.

    Args:
        pred: (B, h, 3) predicted waypoints (x, y, yaw), metres / radians, body frame at t.
        label: (B, h, 3) label waypoints.
        mask: (B, h) 1 = real label step; the "final" step is each sample's last real one.

    Returns:
        {"ade", "fde", "heading_err"}: (B,) each; heading_err in radians, in [0, pi].
    """
    m = mask.to(pred.dtype)
    dist = (pred[..., :2] - label[..., :2]).norm(dim=-1)  # (B, h)
    ade = (dist * m).sum(-1) / m.sum(-1).clamp_min(1.0)
    steps = torch.arange(m.shape[1], device=m.device)
    last = torch.where(m > 0, steps, -1).amax(-1).clamp_min(0)  # (B,) index of the last real step
    idx = last[:, None]
    fde = dist.gather(1, idx)[:, 0]
    yaw_err = wrap_angle(pred[..., 2] - label[..., 2]).abs().gather(1, idx)[:, 0]
    return {"ade": ade, "fde": fde, "heading_err": yaw_err}
