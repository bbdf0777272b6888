"""Tiny versions of the five policies and a fixed tiny batch (B = 4, C = 2, 32x32 depth)."""

from __future__ import annotations

import pytest
import torch

from viden import keys
from viden.data.normalize import Normalizer
from viden.models.baselines import BCConvMLP, BCConvMLPConfig, ViNTRelative, ViNTRelativeConfig
from viden.models.synthetic import random_batch
from viden.models.viden import ViDEN, VidenConfig

SIZE = (32, 32)
CONTEXT = 2
TINY_VIDEN = dict(
    context=CONTEXT,
    image_size=SIZE,
    token_dim=32,
    cnn_channels=(8, 16, 16, 32),
    target_dim=16,
    n_layers=2,
    n_heads=2,
    dropout=0.0,
    unet_channels=(16, 32),
    step_embed_dim=16,
)
TINY_EFFNET = dict(context=CONTEXT, image_size=SIZE, width_mult=0.25, depth_mult=0.34)


def tiny_policy(name: str, normalizer: Normalizer | None = None) -> torch.nn.Module:
    """The named policy at test size (same variants as conf/model/*.yaml)."""
    if name == "viden":
        return ViDEN(VidenConfig(**TINY_VIDEN), normalizer)
    if name == "viden_simplified":
        return ViDEN(VidenConfig(**TINY_VIDEN, use_memory=False, goal_mask_prob=0.5, target_dropout=0.0), normalizer)
    if name == "viden_no_target":
        return ViDEN(VidenConfig(**TINY_VIDEN, use_target=False, use_memory=False), normalizer)
    if name == "bc_convmlp":
        return BCConvMLP(BCConvMLPConfig(**TINY_EFFNET, hidden=(64,), dropout=0.0), normalizer)
    if name == "vint_relative":
        cfg = ViNTRelativeConfig(**TINY_EFFNET, token_dim=32, n_layers=2, n_heads=2, dropout=0.0, hidden=(64,))
        return ViNTRelative(cfg, normalizer)
    raise KeyError(name)


@pytest.fixture
def make_policy():
    """``make_policy(name, normalizer=None)`` builds a tiny policy."""
    return tiny_policy


@pytest.fixture
def tiny_viden_kwargs() -> dict:
    return dict(TINY_VIDEN)


@pytest.fixture
def batch() -> dict[str, torch.Tensor]:
    return random_batch(batch_size=4, context=CONTEXT, horizon=32, image_size=SIZE, seed=0)


@pytest.fixture
def normalizer(batch) -> Normalizer:
    return Normalizer.fit(batch[keys.WAYPOINTS], batch[keys.WAYPOINTS_MASK])


@pytest.fixture(autouse=True)
def _one_thread():
    """Tiny models gain nothing from threads, and 2 shared cores oversubscribed slow everyone down."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
