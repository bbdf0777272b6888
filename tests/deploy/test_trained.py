"""The tiny training experiment's checkpoint, exported: ONNX / TorchScript / eager agree (slow: trains first)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.deploy.conftest import compose
from viden.deploy.runner import PolicyRunner


@pytest.mark.slow
def test_tiny_trained_checkpoint_exports_and_agrees(tiny_demo_file, tmp_path, go2):
    from viden.deploy.export import export_artifact
    from viden.deploy.settings import settings_from_config
    from viden.models.io import load_policy
    from viden.training.train import train

    run = tmp_path / "run"
    overrides = ["model=viden", "experiment=tiny", "data=h5", f"data.path={tiny_demo_file}", "logger=csv"]
    train(compose("train", overrides, run))
    ckpt = run / "checkpoints" / "last.ckpt"
    policy, config = load_policy(ckpt)
    settings = settings_from_config(config, policy.config, go2, timeout_ms=1e6)
    art = export_artifact(policy, settings, tmp_path / "art")
    runners = [PolicyRunner.from_policy(policy, settings, seed=2)]
    slow_ok = {"timeout_ms": 1e6}
    runners += [PolicyRunner.from_artifact(art, b, seed=2, settings=slow_ok) for b in ("onnx", "torchscript")]
    rng = np.random.default_rng(0)
    for i in range(4):
        depth = rng.uniform(0.5, 8.0, (32, 32)).astype(np.float32)
        outs = [r.step(depth, 0.1 * i, target=np.array([3.0, 0.2]) if i != 2 else None) for r in runners]
        assert all(o.reason == "ok" for o in outs)
        for o in outs[1:]:
            assert np.abs(o.action - outs[0].action).max() <= 1e-4
