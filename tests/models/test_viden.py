"""ViDEN specifics: the split API, masks as buffers, memory masking, training-only dropout, validation."""

from __future__ import annotations

import pytest
import torch

from viden import keys
from viden.models.viden import ViDEN, VidenConfig


def test_split_api_equals_predict(batch, normalizer, make_policy):
    torch.manual_seed(0)
    policy = make_policy("viden", normalizer).eval()
    noise = torch.randn(4, 32, 4)
    with torch.no_grad():
        frames = policy.encode_frames(batch[keys.DEPTH], batch[keys.TARGET], batch[keys.TARGET_SEEN])
        assert frames.shape == (4, 3, 32)
        # Per-frame tokens do not depend on the other frames: the deploy runner can cache them.
        last = policy.encode_frames(
            batch[keys.DEPTH][:, -1:], batch[keys.TARGET][:, -1:], batch[keys.TARGET_SEEN][:, -1:]
        )
        torch.testing.assert_close(last[:, 0], frames[:, -1])
        z = policy.condition(
            frames, batch[keys.GOAL], batch[keys.GOAL_MASK], batch[keys.MEMORY_DEPTH], batch[keys.MEMORY_TARGET],
            batch[keys.MEMORY_AGE], batch[keys.MEMORY_VALID],
        )  # fmt: skip
        assert z.shape == (4, 32)
        out = policy.sample(z, noise, num_steps=5)
    torch.testing.assert_close(policy.predict(batch, num_steps=5, noise=noise), out)
    assert not torch.allclose(policy.predict(batch, num_steps=2, noise=noise), out)


def test_masks_are_buffers(make_policy):
    for name, expected in [
        ("viden", [False, False]),
        ("viden_simplified", [True, False]),
        ("viden_no_target", [True, True]),
    ]:
        policy = make_policy(name)
        buffers = dict(policy.named_buffers())
        assert "static_mask" in buffers and "static_mask" not in policy.__dict__
        assert buffers["static_mask"][-2:].tolist() == expected  # [memory, goal] always hidden?
        assert "schedule.alphas_cumprod" in buffers and "normalizer.beta_min" in buffers


def test_invalid_memory_is_ignored_and_valid_memory_used(batch, normalizer, make_policy):
    torch.manual_seed(0)
    policy = make_policy("viden", normalizer).eval()
    noise = torch.randn(4, 32, 4)
    none = dict(batch, **{keys.MEMORY_VALID: torch.zeros(4)})
    other = dict(none, **{keys.MEMORY_DEPTH: torch.rand(4, 1, 32, 32), keys.MEMORY_TARGET: torch.randn(4, 2)})
    torch.testing.assert_close(policy.predict(other, noise=noise), policy.predict(none, noise=noise))
    valid = dict(batch, **{keys.MEMORY_VALID: torch.ones(4)})
    assert not torch.allclose(policy.predict(valid, noise=noise), policy.predict(none, noise=noise))
    # Without the memory keys at all, ViDEN behaves as with "no memory".
    bare = {k: v for k, v in none.items() if not k.startswith("memory_")}
    torch.testing.assert_close(policy.predict(bare, noise=noise), policy.predict(none, noise=noise))


def test_random_masking_only_in_training(batch, normalizer, make_policy):
    policy = make_policy("viden", normalizer)
    losses = {}
    for mode in (True, False):
        policy.train(mode)
        torch.manual_seed(5)
        losses[mode] = policy.compute_loss(batch)["loss"]
        torch.manual_seed(5)
        again = policy.compute_loss(batch)["loss"]
        torch.testing.assert_close(again, losses[mode])
    assert not torch.allclose(losses[True], losses[False])  # goal masking / target dropout changed the input
    assert torch.isfinite(losses[True])


def test_config_validation(tiny_viden_kwargs):
    with pytest.raises(ValueError, match="use_memory"):
        VidenConfig(use_target=False, use_memory=True)
    with pytest.raises(ValueError, match="horizon"):
        VidenConfig(horizon=30)
    with pytest.raises(ValueError, match="goal_mask_prob"):
        VidenConfig(goal_mask_prob=1.5)
    cfg = VidenConfig(**dict(tiny_viden_kwargs, image_size=[32, 32]))
    assert cfg.image_size == (32, 32)  # Hydra lists become tuples
    policy = ViDEN(cfg)
    with pytest.raises(ValueError, match="frame tokens"):
        policy.condition(torch.zeros(1, 5, 32), torch.zeros(1, 2), torch.zeros(1))


def test_sample_with_precomputed_step_films(normalizer, make_policy):
    """``sample`` gives the same trajectory with the step films passed in (the exported planner's constants)."""
    policy = make_policy("viden").eval()
    z, noise = torch.randn(2, policy.config.token_dim), torch.randn(2, policy.config.horizon, 4)
    with torch.no_grad():
        plain = policy.sample(z, noise, 5)
        baked = policy.sample(z, noise, 5, policy.step_films(5))
    assert torch.allclose(plain, baked, atol=1e-6)
    with pytest.raises(ValueError, match="4 step films for 5 DDIM steps"):
        policy.sample(z, noise, 5, policy.step_films(4))


def test_target_dropout_can_hide_the_memory_too(batch, normalizer, tiny_viden_kwargs):
    """With ``dropout_memory`` a dropped sample loses its memory token as well as its targets."""
    kwargs = dict(tiny_viden_kwargs, target_dropout=1.0, goal_mask_prob=0.0, dropout=0.0)
    valid = dict(batch, **{keys.MEMORY_VALID: torch.ones(4)})
    hidden = dict(batch, **{keys.MEMORY_VALID: torch.zeros(4)})
    losses = {}
    for flag in (True, False):
        torch.manual_seed(0)
        policy = ViDEN(VidenConfig(**kwargs, dropout_memory=flag), normalizer).train()
        for name, b in (("valid", valid), ("hidden", hidden)):
            torch.manual_seed(1)
            losses[flag, name] = policy.compute_loss(b)["loss"]
    torch.testing.assert_close(losses[True, "valid"], losses[True, "hidden"])
    assert not torch.allclose(losses[False, "valid"], losses[False, "hidden"])
