"""The five policies on a fixed tiny batch: they learn, predict finite trajectories, use the goal, round-trip."""

from __future__ import annotations

import pytest
import torch

from viden import keys
from viden.models.io import load_policy, save_policy

NAMES = ("viden", "viden_simplified", "viden_no_target", "bc_convmlp", "vint_relative")

HORIZON = 32


def _loss(policy, batch, seed: int) -> torch.Tensor:
    torch.manual_seed(seed)  # same noise / timesteps / masks every step: a fixed objective to overfit
    return policy.compute_loss(batch)["loss"]


@pytest.mark.parametrize("name", NAMES)
def test_overfits_a_tiny_batch(name, batch, normalizer, make_policy):
    torch.manual_seed(0)
    policy = make_policy(name, normalizer).train()
    opt = torch.optim.AdamW(policy.parameters(), lr=3e-3)
    first = _loss(policy, batch, 1).item()
    for _ in range(25):
        loss = _loss(policy, batch, 1)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert _loss(policy, batch, 1).item() < 0.5 * first


@pytest.mark.parametrize("name", NAMES)
def test_predict_shape_and_determinism(name, batch, normalizer, make_policy):
    torch.manual_seed(0)
    policy = make_policy(name, normalizer).eval()
    noise = torch.randn(4, HORIZON, 4, generator=torch.Generator().manual_seed(3))
    out = policy.predict(batch, noise=noise)
    assert out.shape == (4, HORIZON, 4)
    assert torch.isfinite(out).all()
    torch.testing.assert_close(policy.predict(batch, noise=noise), out)
    if name in ("bc_convmlp", "vint_relative"):
        torch.testing.assert_close(out[..., 2:].norm(dim=-1), torch.ones(4, HORIZON))


@pytest.mark.parametrize(
    ("name", "uses_goal"),
    [("viden", True), ("viden_simplified", True), ("vint_relative", True), ("viden_no_target", False),
     ("bc_convmlp", False)],
)  # fmt: skip
def test_goal_masking(name, uses_goal, batch, normalizer, make_policy):
    torch.manual_seed(0)
    policy = make_policy(name, normalizer).eval()
    noise = torch.randn(4, HORIZON, 4, generator=torch.Generator().manual_seed(3))
    shown = dict(batch, **{keys.GOAL_MASK: torch.zeros(4)})
    hidden = dict(batch, **{keys.GOAL_MASK: torch.ones(4)})
    moved = dict(hidden, **{keys.GOAL: batch[keys.GOAL] + 3.0})
    a, b = policy.predict(shown, noise=noise), policy.predict(hidden, noise=noise)
    assert (not torch.allclose(a, b, atol=1e-5)) == uses_goal
    # A hidden goal is really hidden: its value does not matter.
    torch.testing.assert_close(policy.predict(moved, noise=noise), b)


@pytest.mark.parametrize("name", NAMES)
def test_state_dict_round_trip(name, batch, normalizer, tmp_path, make_policy):
    torch.manual_seed(0)
    policy = make_policy(name, normalizer).eval()
    noise = torch.randn(4, HORIZON, 4, generator=torch.Generator().manual_seed(3))
    torch.manual_seed(123)
    fresh = make_policy(name).eval()  # other weights, default normaliser
    fresh.load_state_dict(policy.state_dict())
    torch.testing.assert_close(fresh.normalizer.beta_max, normalizer.beta_max)
    torch.testing.assert_close(fresh.predict(batch, noise=noise), policy.predict(batch, noise=noise))


def test_save_and_load_policy_without_training_code(batch, normalizer, tmp_path, make_policy):
    torch.manual_seed(0)
    policy = make_policy("viden", normalizer).eval()
    model_cfg = {
        "_target_": "viden.models.viden.ViDEN",
        "config": {"_target_": "viden.models.viden.VidenConfig", **dict(policy.config.__dict__)},
    }
    path = save_policy(tmp_path / "p.ckpt", policy, model_cfg, {"seed": 0})
    loaded, config = load_policy(path)
    assert config == {"seed": 0} and not loaded.training
    noise = torch.randn(4, HORIZON, 4)
    torch.testing.assert_close(loaded.predict(batch, noise=noise), policy.predict(batch, noise=noise))
    with pytest.raises(ValueError, match="not a viden checkpoint"):
        torch.save({"state_dict": {}}, tmp_path / "other.ckpt")
        load_policy(tmp_path / "other.ckpt")


def test_checkpoints_from_before_the_kernel_3_default_still_load(batch, normalizer, tmp_path, tiny_viden_kwargs):
    """A ViDEN config without ``unet_kernel`` was written when the default was 5: it loads as kernel 5."""
    from dataclasses import asdict

    from viden.models.viden import ViDEN, VidenConfig

    torch.manual_seed(0)
    old = ViDEN(VidenConfig(**tiny_viden_kwargs, unet_kernel=5), normalizer).eval()
    fields = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(old.config).items() if k != "unet_kernel"}
    model_cfg = {
        "_target_": "viden.models.viden.ViDEN",
        "config": {"_target_": "viden.models.viden.VidenConfig", **fields},
    }
    loaded, _ = load_policy(save_policy(tmp_path / "old.ckpt", old, model_cfg))
    assert loaded.config.unet_kernel == 5
    noise = torch.randn(4, HORIZON, 4)
    torch.testing.assert_close(loaded.predict(batch, noise=noise), old.predict(batch, noise=noise))
