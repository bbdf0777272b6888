"""The U-Net's split FiLM (timestep part + condition part) is the per-block ``Linear(Mish(cond))`` it replaces."""

from __future__ import annotations

import pytest
import torch

from viden.models.unet1d import ConditionalUnet1D


def per_block_reference(unet: ConditionalUnet1D, x, t, z):
    """The textbook forward: every block applies its own FiLM layer to ``cat(emb(t), z)``."""
    cond = torch.cat([unet.step_embed(t), z], dim=-1)
    h, skips = x.transpose(1, 2), []
    for res1, res2, down in unet.down:
        h = res2(res1(h, cond), cond)
        skips.append(h)
        h = down(h)
    for block in unet.mid:
        h = block(h, cond)
    for res1, res2, up in unet.up:
        h = up(res2(res1(torch.cat([h, skips.pop()], dim=1), cond), cond))
    return unet.out(unet.final(h)).transpose(1, 2)


@pytest.mark.parametrize(("channels", "kernel"), [((16, 32), 3), ((8, 16, 32), 5)])
def test_split_film_forward_is_the_per_block_film(channels, kernel):
    torch.manual_seed(0)
    unet = ConditionalUnet1D(4, 24, channels, step_embed_dim=16, kernel_size=kernel).eval()
    x, t, z = torch.randn(3, 16, 4), torch.tensor([0, 37, 99]), torch.randn(3, 24)
    with torch.no_grad():
        ref = per_block_reference(unet, x, t, z)
        assert torch.allclose(unet(x, t, z), ref, atol=1e-5)
        # The sampler's form: the condition part once, the timestep part per step.
        assert torch.allclose(unet.trunk(x, unet.step_film(t) + unet.cond_film(z)), ref, atol=1e-5)
    n_blocks = 2 * len(channels) + 2 + 2 * (len(channels) - 1)
    assert len(unet.res_blocks()) == n_blocks
    assert unet.film_dim == sum(2 * b.out_channels for b in unet.res_blocks())


def test_film_gains_start_at_one():
    """With zeroed FiLM layers every gain is 1 and every bias 0 (the offset turns scales into gains)."""
    unet = ConditionalUnet1D(4, 8, (8, 16), step_embed_dim=8)
    for blk in unet.res_blocks():
        torch.nn.init.zeros_(blk.film[1].weight)
        torch.nn.init.zeros_(blk.film[1].bias)
    film = unet.step_film(torch.tensor([5])) + unet.cond_film(torch.randn(1, 8))
    parts = torch.split(film, unet.film_sizes, dim=1)
    for part in parts:
        gain, bias = part.chunk(2, dim=1)
        assert torch.equal(gain, torch.ones_like(gain)) and torch.equal(bias, torch.zeros_like(bias))
