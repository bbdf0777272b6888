"""Conditional 1-D U-Net noise predictor over a trajectory (after Chi et al., Diffusion Policy).

Every residual block is modulated by FiLM: a per-channel scale and bias predicted from the condition
``[z_t, timestep embedding]``. The trajectory is (B, h, A) outside and (B, A, h) inside (channels first).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


class SinusoidalEmbedding(nn.Module):
    """Diffusion timestep k -> (B, dim) sinusoidal features."""

    def __init__(self, dim: int):
        super().__init__()
        half = dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / max(half - 1, 1))
        self.register_buffer("freqs", freqs, persistent=False)

    def forward(self, t: Tensor) -> Tensor:  # (B,) -> (B, dim)
        x = t.float()[:, None] * self.freqs[None]
        return torch.cat([x.sin(), x.cos()], dim=-1)


class Conv1dBlock(nn.Sequential):
    """Conv1d -> GroupNorm -> Mish, length preserving."""

    def __init__(self, c_in: int, c_out: int, kernel_size: int, n_groups: int):
        super().__init__(
            nn.Conv1d(c_in, c_out, kernel_size, padding=kernel_size // 2), nn.GroupNorm(n_groups, c_out), nn.Mish()
        )


class FiLMResidualBlock(nn.Module):
    """Two conv blocks; the first one's output is scaled and shifted per channel by the condition."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel_size: int, n_groups: int):
        super().__init__()
        self.block1 = Conv1dBlock(c_in, c_out, kernel_size, n_groups)
        self.block2 = Conv1dBlock(c_out, c_out, kernel_size, n_groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:  # (B, c_in, L), (B, cond_dim) -> (B, c_out, L)
        scale, bias = self.film(cond)[:, :, None].chunk(2, dim=1)  # (B, c_out, 1) each
        out = self.block1(x) * (1.0 + scale) + bias
        return self.block2(out) + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """epsilon_theta(x_k, k, z): predicts the noise in a noisy (B, h, A) trajectory.

    Args:
        action_dim: A, features per step (4: dx, dy, cos, sin).
        cond_dim: size of the global condition z_t.
        channels: channels per level, e.g. (64, 128, 256); the length halves between levels,
            so h must be divisible by 2 ** (len(channels) - 1).
        step_embed_dim: size of the timestep embedding.
        kernel_size: temporal kernel of the conv blocks.
        n_groups: GroupNorm groups (must divide every channel count).
    """

    def __init__(
        self,
        action_dim: int,
        cond_dim: int,
        channels: tuple[int, ...] = (64, 128, 256),
        step_embed_dim: int = 128,
        kernel_size: int = 5,
        n_groups: int = 8,
    ):
        super().__init__()
        self.step_embed = nn.Sequential(
            SinusoidalEmbedding(step_embed_dim),
            nn.Linear(step_embed_dim, 4 * step_embed_dim),
            nn.Mish(),
            nn.Linear(4 * step_embed_dim, step_embed_dim),
        )
        c = step_embed_dim + cond_dim
        dims = [action_dim, *channels]
        n = len(channels)

        def res(a: int, b: int) -> FiLMResidualBlock:
            return FiLMResidualBlock(a, b, c, kernel_size, n_groups)

        self.down = nn.ModuleList(
            nn.ModuleList(
                [
                    res(dims[i], dims[i + 1]),
                    res(dims[i + 1], dims[i + 1]),
                    nn.Conv1d(dims[i + 1], dims[i + 1], 3, 2, 1) if i < n - 1 else nn.Identity(),
                ]
            )
            for i in range(n)
        )
        self.mid = nn.ModuleList([res(channels[-1], channels[-1]), res(channels[-1], channels[-1])])
        # Level i + 1 -> i: the input is the coarser features concatenated with level i + 1's skip.
        self.up = nn.ModuleList(
            nn.ModuleList(
                [
                    res(2 * channels[i + 1], channels[i]),
                    res(channels[i], channels[i]),
                    nn.ConvTranspose1d(channels[i], channels[i], 4, 2, 1),
                ]
            )
            for i in reversed(range(n - 1))
        )
        self.final = Conv1dBlock(channels[0], channels[0], kernel_size, n_groups)
        self.out = nn.Conv1d(channels[0], action_dim, 1)

    def forward(self, x: Tensor, t: Tensor, z: Tensor) -> Tensor:
        """(B, h, A) noisy trajectory, (B,) timesteps, (B, cond_dim) condition -> (B, h, A) predicted noise."""
        cond = torch.cat([self.step_embed(t), z], dim=-1)  # (B, step_embed_dim + cond_dim)
        x = x.transpose(1, 2)  # (B, A, h)
        skips = []
        for res1, res2, down in self.down:
            x = res2(res1(x, cond), cond)  # (B, c_i, h / 2^i)
            skips.append(x)
            x = down(x)
        for block in self.mid:
            x = block(x, cond)
        for res1, res2, up in self.up:  # the finest level's skip is not needed: its up block ends the path
            x = res2(res1(torch.cat([x, skips.pop()], dim=1), cond), cond)
            x = up(x)
        return self.out(self.final(x)).transpose(1, 2)  # (B, h, A)
