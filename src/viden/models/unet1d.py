"""Conditional 1-D U-Net noise predictor over a trajectory (after Chi et al., Diffusion Policy).

Every residual block is modulated by FiLM: a per-channel scale and bias predicted from the condition
``[timestep embedding, z_t]``. The trajectory is (B, h, A) outside and (B, A, h) inside (channels first).

The FiLM layers are ``Linear(Mish(cond))`` and Mish is elementwise, so each splits exactly into a timestep
part and a condition part: ``film = W_t Mish(emb(k)) + b + W_z Mish(z)``. ``forward`` is written that way
(:meth:`ConditionalUnet1D.step_film` + :meth:`ConditionalUnet1D.cond_film`, then
:meth:`ConditionalUnet1D.trunk`), so that a sampler can compute the condition part once per trajectory and
the timestep part once per schedule (the exported planner bakes it in as constants) instead of running the
timestep MLP and the 2 x levels x 3 FiLM layers at every denoising step.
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

    @property
    def out_channels(self) -> int:
        return self.film[1].out_features // 2

    def modulated(self, x: Tensor, gain: Tensor, bias: Tensor) -> Tensor:
        """(B, c_in, L), gain = 1 + scale and bias (B, c_out, 1) -> (B, c_out, L)."""
        return self.block2(self.block1(x) * gain + bias) + self.skip(x)

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:  # (B, c_in, L), (B, cond_dim) -> (B, c_out, L)
        scale, bias = self.film(cond)[:, :, None].chunk(2, dim=1)  # (B, c_out, 1) each
        return self.modulated(x, 1.0 + scale, bias)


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
        self.step_embed_dim = step_embed_dim
        self.film_act = nn.Mish()  # the FiLM layers' own Mish, applied to each part of the condition
        # The FiLM features of all blocks in forward order, each block's [scale (c), bias (c)]; the offset
        # turns the scales into gains (1 + scale).
        sizes = [2 * blk.out_channels for blk in self.res_blocks()]
        offset = torch.cat([torch.tensor([1.0] * (n // 2) + [0.0] * (n // 2)) for n in sizes])
        self.register_buffer("film_offset", offset, persistent=False)
        self.film_sizes = sizes

    def res_blocks(self) -> list[FiLMResidualBlock]:
        """The FiLM residual blocks in the order ``trunk`` applies them."""
        blocks = [blk for res1, res2, _ in self.down for blk in (res1, res2)]
        return blocks + list(self.mid) + [blk for res1, res2, _ in self.up for blk in (res1, res2)]

    @property
    def film_dim(self) -> int:
        """F: FiLM features of all blocks together (2 x their output channels)."""
        return sum(self.film_sizes)

    def step_film(self, t: Tensor) -> Tensor:
        """(B,) timesteps -> (B, F) their part of every block's FiLM (gains include the 1)."""
        e, blocks = self.step_embed_dim, self.res_blocks()
        w_t = torch.cat([blk.film[1].weight[:, :e] for blk in blocks])  # (F, E)
        b = torch.cat([blk.film[1].bias for blk in blocks])  # (F,)
        return self.film_act(self.step_embed(t)) @ w_t.T + (b + self.film_offset)

    def cond_film(self, z: Tensor) -> Tensor:
        """(B, cond_dim) -> (B, F) the condition's part of every block's FiLM (the same at every step)."""
        w_z = torch.cat([blk.film[1].weight[:, self.step_embed_dim :] for blk in self.res_blocks()])  # (F, D)
        return self.film_act(z) @ w_z.T

    def trunk(self, x: Tensor, film: Tensor) -> Tensor:
        """(B, h, A) noisy trajectory and (B, F) ``step_film + cond_film`` -> (B, h, A) prediction."""
        parts = torch.split(film[:, :, None], self.film_sizes, dim=1)  # [(B, 2 c, 1)] per block
        films = iter([p.chunk(2, dim=1) for p in parts])  # (gain, bias) per block
        x = x.transpose(1, 2)  # (B, A, h)
        skips = []
        for res1, res2, down in self.down:
            x = res2.modulated(res1.modulated(x, *next(films)), *next(films))  # (B, c_i, h / 2^i)
            skips.append(x)
            x = down(x)
        for block in self.mid:
            x = block.modulated(x, *next(films))
        for res1, res2, up in self.up:  # the finest level's skip is not needed: its up block ends the path
            x = torch.cat([x, skips.pop()], dim=1)
            x = res2.modulated(res1.modulated(x, *next(films)), *next(films))
            x = up(x)
        return self.out(self.final(x)).transpose(1, 2)  # (B, h, A)

    def forward(self, x: Tensor, t: Tensor, z: Tensor) -> Tensor:
        """(B, h, A) noisy trajectory, (B,) timesteps, (B, cond_dim) condition -> (B, h, A) predicted noise."""
        return self.trunk(x, self.step_film(t) + self.cond_film(z))
