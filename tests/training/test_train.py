"""End-to-end training runs at `experiment=tiny` on the tiny demo file, for every model."""

from __future__ import annotations

import pytest
import torch

from viden.models.io import load_policy
from viden.models.synthetic import random_batch
from viden.training.train import train

NAMES = ("viden", "viden_simplified", "viden_no_target", "bc_convmlp", "vint_relative", "viden_m")


@pytest.mark.parametrize("name", NAMES)
def test_tiny_training_run(name, tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    cfg = compose_train(tmp_path, tiny_overrides(tiny_demo_file, name))
    metrics, objects = train(cfg)
    for key in ("train/loss", "val/ade", "val/fde", "val/heading_err", "val/ade_masked", "val/loss"):
        assert key in metrics and torch.isfinite(torch.tensor(metrics[key])), key
    assert objects["trainer"].global_step == 6
    ckpt_dir = tmp_path / "run" / "checkpoints"
    assert (ckpt_dir / "last.ckpt").is_file() and list(ckpt_dir.glob("best_epoch*.ckpt"))
    # The checkpoint is self-describing and safe to load.
    ckpt = torch.load(ckpt_dir / "last.ckpt", weights_only=True)
    assert ckpt["viden"]["config"]["model"]["_target_"] == cfg.model._target_
    assert ckpt["viden"]["config"]["data"]["context"] == 2
    policy, config = load_policy(ckpt_dir / "last.ckpt")
    trained = objects["policy"]
    torch.testing.assert_close(policy.normalizer.beta_max, objects["datamodule"].normalizer.beta_max)
    batch = random_batch(batch_size=2, context=2, horizon=32, image_size=(32, 32))
    out = policy.predict(batch, noise=torch.zeros(2, 32, 4))
    assert out.shape == (2, 32, 4) and torch.isfinite(out).all()
    # EMA weights (default) and raw weights are both there; the raw ones are the trained policy's.
    raw, _ = load_policy(ckpt_dir / "last.ckpt", ema=False)
    for (k, a), b in zip(raw.state_dict().items(), trained.state_dict().values()):
        torch.testing.assert_close(a, b.cpu(), msg=k)
    assert config["seed"] == cfg.seed
