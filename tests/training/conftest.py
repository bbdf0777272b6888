"""Fixtures for training tests: conf/train.yaml composed as Hydra would, pointed at a tiny demo file."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

REPO = Path(__file__).resolve().parents[2]


def _compose_train(tmp_path: Path, overrides: list[str]):
    """conf/train.yaml composed as Hydra would for a run whose folder is ``tmp_path / "run"``."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    defaults = OmegaConf.load(REPO / "conf" / "train.yaml").defaults
    has_module = any(isinstance(d, dict) and "module" in d for d in defaults)
    extra = [] if has_module else ["+module=default"]  # until conf/train.yaml lists the module group
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, *extra], return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(tmp_path / "run")
        cfg.hydra.job.num = 0
        if not has_module:  # appended after the experiment: re-apply the experiment's module settings
            cfg.module = OmegaConf.merge(cfg.module, OmegaConf.load(REPO / "conf/experiment/tiny.yaml").module)
            for o in overrides:  # ... and the caller's module overrides on top again
                if o.startswith("module."):
                    key, value = o.split("=", 1)
                    OmegaConf.update(cfg, key, yaml.safe_load(value))
    HydraConfig.instance().set_config(cfg)
    return cfg


def _tiny_overrides(demo_file: Path, model: str, *more: str) -> list[str]:
    return [f"model={model}", "experiment=tiny", "data=h5", f"data.path={demo_file}", "logger=csv", *more]


@pytest.fixture
def compose_train():
    """``compose_train(tmp_path, overrides) -> DictConfig`` (the run folder is ``tmp_path / "run"``)."""
    return _compose_train


@pytest.fixture
def tiny_overrides():
    """``tiny_overrides(demo_file, model, *more) -> list[str]``: experiment=tiny on that demo file."""
    return _tiny_overrides


@pytest.fixture(autouse=True)
def _one_thread():
    """Tiny models gain nothing from threads, and 2 shared cores oversubscribed slow everyone down."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
