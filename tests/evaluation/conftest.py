"""Fixtures of the evaluation tests: hand-made scenes with known outcomes and tiny random ViDEN and baseline
checkpoints."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

from tests import conftest as root  # the shared helpers: root.compose_config, root.make_tiny_demos
from viden.sim.robots import RobotSpec, get_robot
from viden.sim.scene import Box, Scene, Target, save_scene

TINY = dict(context=2, horizon=32, image_size=(32, 32), token_dim=32, cnn_channels=(8, 8, 16, 16), target_dim=8,
            n_layers=1, n_heads=2, unet_channels=(16, 32), step_embed_dim=16, unet_groups=8)  # fmt: skip


def straight_ahead(name: str = "ahead", distance: float = 4.0, time_limit: float = 8.0, level: str = "easy") -> Scene:
    """The human ``distance`` m straight ahead of the robot, nothing in between."""
    return Scene(name, (-2.0, 0.0, 0.0), Target((-2.0 + distance, 0.0)), level=level, time_limit=time_limit)


def blocked(name: str = "blocked", time_limit: float = 8.0, level: str = "moderate") -> Scene:
    """The human 5 m ahead behind a 1.6 m wide crate whose near face is 2.7 m ahead of the robot's centre."""
    crate = Box(0.5, 0.0, 0.6, 1.6, 0.0, 1.0)
    return Scene(name, (-2.5, 0.0, 0.0), Target((2.5, 0.0)), (crate,), level=level, time_limit=time_limit)


def aside(name: str = "aside", time_limit: float = 4.0, level: str = "easy") -> Scene:
    """The human 3 m to the robot's left: driving straight never gets within the goal radius."""
    return Scene(name, (-2.0, 0.0, 0.0), Target((-2.0, 3.0)), level=level, time_limit=time_limit)


@pytest.fixture(scope="session")
def helpers():
    """The shared ``tests/conftest.py`` module (``compose_config``, ``make_tiny_demos``)."""
    return root


@pytest.fixture(scope="session")
def scenes() -> SimpleNamespace:
    """The scene builders: ``straight_ahead``, ``blocked``, ``aside``."""
    return SimpleNamespace(straight_ahead=straight_ahead, blocked=blocked, aside=aside)


@pytest.fixture(scope="session")
def go2() -> RobotSpec:
    """The Go2 of ``conf/robot/go2.yaml`` (radius 0.35 m, 1.0 m/s)."""
    return get_robot("go2")


@pytest.fixture
def scene_folder(tmp_path: Path) -> Path:
    """Two scene files: ``ahead`` (level easy) and ``blocked`` (level moderate), short time limits."""
    folder = tmp_path / "scenes"
    save_scene(straight_ahead(time_limit=6.0), folder / "ahead.yaml")
    save_scene(blocked(time_limit=4.0), folder / "blocked.yaml")
    return folder


@pytest.fixture(scope="session")
def tiny_ckpt(tmp_path_factory) -> Path:
    """A randomly initialised tiny ViDEN (32x32 depth) saved with ``save_policy`` (model name "viden")."""
    from viden.data.normalize import Normalizer
    from viden.models.io import save_policy
    from viden.models.viden import ViDEN, VidenConfig

    torch.manual_seed(0)
    norm = Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15)
    policy = ViDEN(VidenConfig(**TINY), norm).eval()
    cfg = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(VidenConfig(**TINY)).items()}
    model_cfg = {"_target_": "viden.models.viden.ViDEN",
                 "config": {"_target_": "viden.models.viden.VidenConfig", **cfg}}  # fmt: skip
    path = tmp_path_factory.mktemp("ckpt") / "tiny.ckpt"
    return save_policy(path, policy, model_cfg, {"model_name": "viden", "data": {"rate_hz": 10.0}})


TINY_EFFNET = dict(context=2, horizon=32, image_size=[32, 32], width_mult=0.25, depth_mult=0.34, dropout=0.0)
BASELINES = {  # the regression baselines of Table I at tiny sizes: model name -> (class, config class, fields)
    "bc_convmlp": ("BCConvMLP", "BCConvMLPConfig", dict(TINY_EFFNET, target_dim=8, hidden=[32])),
    "vint_relative": ("ViNTRelative", "ViNTRelativeConfig",
                      dict(TINY_EFFNET, token_dim=16, n_layers=1, n_heads=2, hidden=[32])),
}  # fmt: skip


@pytest.fixture(scope="session")
def baseline_ckpts(tmp_path_factory) -> dict[str, Path]:
    """Randomly initialised tiny ``bc_convmlp`` and ``vint_relative`` saved with ``save_policy`` (model names kept)."""
    from viden.data.normalize import Normalizer
    from viden.models import baselines
    from viden.models.io import save_policy

    folder, paths = tmp_path_factory.mktemp("baselines"), {}
    for name, (policy_cls, config_cls, fields) in BASELINES.items():
        torch.manual_seed(0)
        norm = Normalizer(torch.tensor([-0.03, -0.12]), torch.tensor([0.15, 0.12]), 0.15)
        policy = getattr(baselines, policy_cls)(getattr(baselines, config_cls)(**fields), norm).eval()
        mod = "viden.models.baselines"
        model_cfg = {"_target_": f"{mod}.{policy_cls}", "config": {"_target_": f"{mod}.{config_cls}", **fields}}
        config = {"model_name": name, "data": {"rate_hz": 10.0}}
        paths[name] = save_policy(folder / f"{name}.ckpt", policy, model_cfg, config)
    return paths
