"""On a CUDA GPU (``make test-gpu``; skipped where torch sees none): a few ``bf16-mixed`` steps of the paper-size ViDEN
(``experiment=paper``, ``trainer=gpu``), the export of that GPU-trained checkpoint, and its closed-loop evaluation on
the CPU, where deployment and evaluation run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

pytestmark = [
    pytest.mark.gpu,
    pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU (torch.cuda.is_available() is False)"),
]

STEPS = 4


@pytest.fixture(scope="module")
def gpu_run(tmp_path_factory) -> dict:
    """``train.py experiment=paper model=viden`` (trainer=gpu, bf16-mixed) for 4 steps of batch 8 on the tiny demo
    file (32x32 depth, resized to the paper's 96x96)."""
    from tests.conftest import compose_config, make_tiny_demos
    from viden.demofile.file import write_demos
    from viden.training.train import train

    tmp = tmp_path_factory.mktemp("gpu")
    camera, demos = make_tiny_demos()
    write_demos(tmp / "tiny.h5", demos, camera=camera, rate_hz=10.0, source="fixture")
    overrides = ["experiment=paper", "model=viden", "data=h5", f"data.path={tmp / 'tiny.h5'}", "data.batch_size=8",
                 "data.num_workers=2", f"trainer.max_steps={STEPS}", "trainer.max_epochs=1",
                 "trainer.limit_val_batches=1", "trainer.enable_progress_bar=false", "callbacks.progress_bar=null",
                 "callbacks.last.every_n_train_steps=2", "logger=none"]  # fmt: skip
    metrics, objects = train(compose_config("train", overrides, tmp / "run"))
    return dict(metrics=metrics, objects=objects, ckpt=tmp / "run" / "checkpoints" / "last.ckpt", tmp=tmp)


def test_the_paper_size_viden_trains_in_bf16_on_the_gpu(gpu_run):
    trainer, policy = gpu_run["objects"]["trainer"], gpu_run["objects"]["policy"]
    assert trainer.precision == "bf16-mixed" and trainer.strategy.root_device.type == "cuda"
    assert trainer.global_step == STEPS
    assert sum(p.numel() for p in policy.parameters()) > 9e6  # paper size (9.8 M)
    assert all(p.dtype == torch.float32 for p in policy.parameters())  # autocast: the weights stay fp32
    assert math.isfinite(gpu_run["metrics"]["train/loss"]) and math.isfinite(gpu_run["metrics"]["val/ade"])
    ckpt = torch.load(gpu_run["ckpt"], map_location="cpu", weights_only=True)
    assert ckpt["global_step"] == STEPS
    assert all(torch.isfinite(v).all() for v in ckpt["state_dict"].values() if v.is_floating_point())


def test_the_gpu_trained_checkpoint_exports_and_its_runners_agree(gpu_run):
    from viden.deploy.export import export_artifact
    from viden.deploy.runner import PolicyRunner
    from viden.deploy.settings import settings_from_config
    from viden.models.io import load_policy
    from viden.sim.robots import get_robot

    robot = get_robot("go2")
    policy, config = load_policy(gpu_run["ckpt"])  # onto the CPU
    assert next(policy.parameters()).device.type == "cpu"
    artifact = export_artifact(policy, settings_from_config(config, policy.config, robot), gpu_run["tmp"] / "artifact")
    slow_ok = {"timeout_ms": 1e6}
    runners = [PolicyRunner.from_checkpoint(gpu_run["ckpt"], robot=robot, seed=3, settings=slow_ok)]
    runners.append(PolicyRunner.from_artifact(artifact, "onnx", seed=3, settings=slow_ok))
    rng = np.random.default_rng(7)
    for i in range(4):
        depth = rng.uniform(0.3, 9.0, (96, 96)).astype(np.float32)
        target = np.array([3.0 + i, -1.0]) if i % 2 else None
        eager, onnx = (r.step(depth, 0.1 * i, target=target, odom=np.array([0.1 * i, 0.0, 0.0])) for r in runners)
        assert eager.reason == onnx.reason == "ok"
        np.testing.assert_allclose(onnx.full, eager.full, atol=1e-4)


def test_the_gpu_trained_checkpoint_evaluates_on_the_cpu(gpu_run):
    from tests.conftest import compose_config
    from viden.evaluation.run import evaluate
    from viden.sim.scene import Scene, Target, save_scene

    scene = save_scene(Scene("ahead", (-2.0, 0.0, 0.0), Target((2.0, 0.0)), level="easy", time_limit=4.0),
                       gpu_run["tmp"] / "scenes" / "ahead.yaml")  # fmt: skip
    out: Path = gpu_run["tmp"] / "eval"
    overrides = ["workers=1", "progress=false", "backend=eager", f"checkpoints=[{gpu_run['ckpt']}]", "suite=scenes",
                 f"suite.path={scene}", "runs=1", "gifs=0", "trajectory_plots=false"]  # fmt: skip
    results = evaluate(compose_config("eval", overrides, out))
    assert list(results["models"]) == ["viden"] and results["levels"] == ["easy"]
    (trial,) = results["trials"]
    assert trial["success"] + trial["collision"] + trial["timeout"] == 1 and trial["frames"] > 0
    assert (out / "results.json").is_file()
