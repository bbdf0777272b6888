"""Fixtures for training tests: conf/train.yaml composed as Hydra would, pointed at a tiny demo file."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _compose_train(tmp_path: Path, overrides: list[str]):
    """conf/train.yaml composed as Hydra would for a run whose folder is ``tmp_path / "run"``."""
    from tests.conftest import compose_config

    return compose_config("train", overrides, tmp_path / "run")


def tiny_start(folder: Path, model: str = "viden") -> tuple[Path, Path]:
    """A tiny ``model`` trained 2 steps on its own tiny demo file in ``folder``: (the demo file, its last.ckpt)."""
    import torch

    from tests.conftest import make_tiny_demos
    from viden.demofile.file import write_demos
    from viden.training.train import train

    camera, demos = make_tiny_demos()
    demo_file = folder / "tiny.h5"
    write_demos(demo_file, demos, camera=camera, rate_hz=10.0, source="fixture")
    torch.set_num_threads(1)
    train(_compose_train(folder / "parent", _tiny_overrides(demo_file, model, "logger=none", "trainer.max_steps=2")))
    return demo_file, folder / "parent" / "run" / "checkpoints" / "last.ckpt"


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
