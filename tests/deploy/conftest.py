"""Fixtures of the deploy tests: a tiny ViDEN (and tiny regression baselines) with a fitted-looking normaliser,
saved as checkpoints."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import torch

TINY = dict(
    context=2,
    horizon=32,
    image_size=(32, 32),
    token_dim=32,
    cnn_channels=(8, 8, 16, 16),
    target_dim=8,
    n_layers=1,
    n_heads=2,
    unet_channels=(16, 32),
    step_embed_dim=16,
    unet_groups=8,
)


def tiny_policy(seed: int = 0):
    """A randomly initialised tiny ViDEN whose normaliser looks fitted on walking demos (10 Hz)."""
    from viden.data.normalize import Normalizer
    from viden.models.viden import ViDEN, VidenConfig

    torch.manual_seed(seed)
    policy = ViDEN(VidenConfig(**TINY), Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15))
    return policy.eval()


TINY_EFFNET = dict(context=2, horizon=32, image_size=(32, 32), width_mult=0.25, depth_mult=0.34, dropout=0.0)
BASELINES = {  # the regression baselines at tiny sizes: (policy class, config class, config fields)
    "bc_convmlp": ("BCConvMLP", "BCConvMLPConfig", dict(TINY_EFFNET, target_dim=8, hidden=(32,))),
    "vint_relative": (
        "ViNTRelative",
        "ViNTRelativeConfig",
        dict(TINY_EFFNET, token_dim=16, n_layers=1, n_heads=2, hidden=(32,)),
    ),
}


def tiny_baseline(name: str, seed: int = 0):
    """A randomly initialised tiny regression baseline (``BASELINES`` key) with :func:`tiny_policy`'s normaliser."""
    from viden.data.normalize import Normalizer
    from viden.models import baselines

    policy_cls, config_cls, fields = BASELINES[name]
    torch.manual_seed(seed)
    norm = Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15)
    return getattr(baselines, policy_cls)(getattr(baselines, config_cls)(**fields), norm).eval()


def baseline_cfg(name: str) -> dict:
    """The Hydra model config of :func:`tiny_baseline` (what a training run stores in its checkpoint)."""
    policy_cls, config_cls, fields = BASELINES[name]
    cfg = {k: list(v) if isinstance(v, tuple) else v for k, v in fields.items()}
    module = "viden.models.baselines"
    return {"_target_": f"{module}.{policy_cls}", "config": {"_target_": f"{module}.{config_cls}", **cfg}}


def model_cfg() -> dict:
    from viden.models.viden import VidenConfig

    cfg = asdict(VidenConfig(**TINY))
    cfg = {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()}
    return {"_target_": "viden.models.viden.ViDEN", "config": {"_target_": "viden.models.viden.VidenConfig", **cfg}}


@pytest.fixture(scope="session")
def tiny_ckpt(tmp_path_factory) -> Path:
    """A ``save_policy`` checkpoint of :func:`tiny_policy`, with a run config giving the data settings."""
    from viden.models.io import save_policy

    path = tmp_path_factory.mktemp("ckpt") / "tiny.ckpt"
    config = {"data": {"context": 2, "spacing": 2, "goal_lambda": 2.5, "memory_max_age": 5.0, "max_depth": 10.0}}
    return save_policy(path, tiny_policy(), model_cfg(), config)


@pytest.fixture(scope="session")
def go2():
    from viden.sim.robots import RobotSpec

    return RobotSpec("go2", radius=0.35, max_lin=1.0, max_ang=1.5, holonomic=True, camera_height=0.28)


@pytest.fixture(scope="session")
def artifact(tiny_ckpt, go2, tmp_path_factory) -> Path:
    """The tiny checkpoint exported (ONNX + TorchScript) for the Go2; the ONNX graph optimiser (on by default)
    is skipped to halve the export time (the slow ``test_trained`` and the entry-point test export with it)."""
    from viden.deploy.export import export_artifact
    from viden.deploy.settings import settings_from_config
    from viden.models.io import load_policy

    policy, config = load_policy(tiny_ckpt)
    settings = settings_from_config(config, policy.config, go2)
    return export_artifact(policy, settings, tmp_path_factory.mktemp("artifact"), optimize=False)


@pytest.fixture(autouse=True)
def _one_thread():
    """Tiny models gain nothing from threads, and oversubscribed shared cores slow every developer down."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def wall_depth(distance: float, size: tuple[int, int] = (32, 32)) -> np.ndarray:
    """A flat wall ``distance`` metres ahead, in metres."""
    return np.full(size, distance, np.float32)


def compose(config_name: str, overrides: list[str], output_dir: Path):
    """``tests/conftest.py``'s ``compose_config`` (that module is shadowed by this one's name here)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_root_conftest", Path(__file__).parents[1] / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.compose_config(config_name, overrides, output_dir)


@pytest.fixture(scope="session")
def k4(tiny_ckpt, go2, tmp_path_factory):
    """The tiny checkpoint exported with 4 candidates and 2 s of obstacle memory, ONNX + OpenVINO (converted at
    export): (policy, settings, folder); the candidates tests of ONNX Runtime and OpenVINO share it."""
    from viden.deploy.export import export_artifact
    from viden.deploy.settings import settings_from_config
    from viden.models.io import load_policy

    policy, config = load_policy(tiny_ckpt)
    settings = settings_from_config(config, policy.config, go2, candidates=4, memory_s=2.0, timeout_ms=1e6)
    out = tmp_path_factory.mktemp("k4")
    export_artifact(policy, settings, out, formats=("onnx", "openvino"), optimize=False)
    return policy, settings, out
