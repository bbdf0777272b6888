"""Small building blocks shared by the policies: MLPs, the 4-layer depth CNN, goal masking and the masked loss."""

from __future__ import annotations

import itertools

import torch
from torch import Tensor, nn


class MLP(nn.Sequential):
    """Linear -> SiLU -> ... -> Linear; ``dims`` = (in, hidden..., out)."""

    def __init__(self, dims: tuple[int, ...] | list[int], dropout: float = 0.0):
        layers: list[nn.Module] = []
        for i, (a, b) in enumerate(itertools.pairwise(dims)):
            layers.append(nn.Linear(a, b))
            if i < len(dims) - 2:
                layers += [nn.SiLU(), nn.Dropout(dropout)] if dropout > 0 else [nn.SiLU()]
        super().__init__(*layers)


class DepthCNN(nn.Module):
    """The paper's four-layer CNN: (B, 1, H, W) depth in [0, 1] -> (B, out_dim) features.

    Each layer is a stride-2 conv -> GroupNorm -> SiLU; the last map is average-pooled to a coarse
    grid (keeping where obstacles are: left / right / up / down) and projected linearly. The pooling
    kernel is fixed from ``image_size`` (a plain ``AvgPool2d``, so the network exports to ONNX); an axis
    whose map size is not a multiple of the ``pool`` grid is kept at full resolution.
    """

    def __init__(
        self,
        out_dim: int,
        image_size: tuple[int, int] = (96, 96),
        channels: tuple[int, ...] = (32, 64, 128, 256),
        pool: tuple[int, int] = (3, 3),
        in_channels: int = 1,
    ):
        super().__init__()
        layers: list[nn.Module] = []
        c_in, size = in_channels, list(image_size)
        for i, c in enumerate(channels):
            k = 5 if i == 0 else 3
            layers += [nn.Conv2d(c_in, c, k, stride=2, padding=k // 2), nn.GroupNorm(min(8, c), c), nn.SiLU()]
            c_in, size = c, [(s + 1) // 2 for s in size]  # ceil(s / 2) for odd kernels, padding k // 2
        self.conv = nn.Sequential(*layers)
        grid = [p if s % p == 0 else s for s, p in zip(size, pool)]  # (gh, gw) output cells
        self.pool = nn.AvgPool2d((size[0] // grid[0], size[1] // grid[1]))
        self.proj = nn.Linear(c_in * grid[0] * grid[1], out_dim)

    def forward(self, x: Tensor) -> Tensor:  # (B, C_in, H, W) -> (B, out_dim)
        return self.proj(self.pool(self.conv(x)).flatten(1))


def training_goal_mask(goal_mask: Tensor, prob: float, training: bool) -> Tensor:
    """The goal mask m the network sees: the batch's own (1 = no goal available) OR Bernoulli(prob) in training.

    Args:
        goal_mask: (B,) float, 1 = goal hidden.
        prob: the paper's p_m.
        training: apply the random masking (``module.training``).

    Returns:
        (B,) bool, True = goal token masked.
    """
    m = goal_mask > 0.5
    if training and prob > 0:
        m = m | (torch.rand(m.shape, device=m.device) < prob)
    return m


def masked_mse(pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
    """Mean squared error over the valid steps: (B, h, A), (B, h, A), (B, h) 1 = valid -> scalar."""
    w = mask.to(pred.dtype)[..., None].expand_as(pred)
    return ((pred - target) ** 2 * w).sum() / w.sum().clamp_min(1.0)
