"""Synthetic batches with the shapes of :mod:`viden.keys`, for tests, benchmarks and export checks.

The labels are constant-speed arcs whose curvature is encoded in the depth image (a bright band on
the side the arc turns to), so a policy can learn the mapping and overfitting tests mean something.
"""

from __future__ import annotations

import torch
from torch import Tensor

from viden import keys


def random_batch(
    batch_size: int = 4,
    context: int = 2,
    horizon: int = 32,
    image_size: tuple[int, int] = (32, 32),
    seed: int = 0,
    speed: float = 0.08,
) -> dict[str, Tensor]:
    """A fixed random batch (same ``seed`` -> same tensors).

    Args:
        batch_size: B.
        context: C (the batch holds C + 1 frames).
        horizon: h.
        image_size: (H, W).
        seed: generator seed.
        speed: metres per step of the label arcs.

    Returns:
        Every key of ``viden.keys`` except ACTION: OBSERVATION_KEYS + WAYPOINTS + WAYPOINTS_MASK.
    """
    g = torch.Generator().manual_seed(seed)
    b, n, (hh, ww) = batch_size, context + 1, image_size
    curv = (torch.rand(b, generator=g) * 2 - 1) * 0.5  # (B,) 1/m
    s = speed * torch.arange(1, horizon + 1, dtype=torch.float32)  # (h,) arc length
    yaw = curv[:, None] * s  # (B, h)
    safe = torch.where(curv.abs() < 1e-4, torch.full_like(curv, 1e-4), curv)[:, None]
    x, y = torch.sin(yaw) / safe, (1 - torch.cos(yaw)) / safe
    waypoints = torch.stack([x, y, yaw], dim=-1)  # (B, h, 3)
    mask = torch.ones(b, horizon)
    mask[0, horizon - 4 :] = 0.0  # one demo ends early
    depth = torch.rand(b, n, 1, hh, ww, generator=g) * 0.2 + 0.5
    cols = torch.linspace(-1, 1, ww)
    band = (cols[None] * torch.sign(curv)[:, None] > 0).float() * curv.abs()[:, None]  # (B, W)
    depth = (depth + band[:, None, None, None, :]).clamp(0, 1)
    target = waypoints[:, -1:, :2].expand(b, n, 2).clone() + torch.randn(b, n, 2, generator=g) * 0.05
    seen = (torch.rand(b, n, generator=g) > 0.3).float()
    goal_mask = torch.zeros(b)
    goal_mask[-1] = 1.0  # one task-agnostic sample
    return {
        keys.DEPTH: depth,
        keys.TARGET: target * seen[..., None],
        keys.TARGET_SEEN: seen,
        keys.GOAL: waypoints[:, -1, :2].clone(),
        keys.GOAL_MASK: goal_mask,
        keys.MEMORY_DEPTH: depth[:, -1].clone(),
        keys.MEMORY_TARGET: target[:, -1].clone(),
        keys.MEMORY_AGE: torch.rand(b, generator=g) * 3.0,
        keys.MEMORY_VALID: (torch.arange(b) % 2).float(),
        keys.WAYPOINTS: waypoints,
        keys.WAYPOINTS_MASK: mask,
    }
