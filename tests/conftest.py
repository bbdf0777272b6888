"""Shared fixtures: tiny synthetic data in tmp_path, Hydra configs composed for tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
REALDATA = REPO.parent / "shared" / "realdata"


@pytest.fixture
def realdata() -> Path:
    """The real recordings of ``../shared/realdata`` (skips the test when the folder is absent)."""
    if not REALDATA.is_dir():
        pytest.skip(f"real recordings not found at {REALDATA}")
    return REALDATA


def make_tiny_demos(n: int = 4, frames: int = 60, size: int = 32, seed: int = 0):
    """Demos that walk towards a static target at constant speed, the last one task-agnostic.

    Demo k walks along a circle arc of curvature (k - 1) * 0.1 1/m at 0.8 m/s (10 Hz) towards a target
    placed 1 m beyond its end; depth is a wall whose distance shrinks as the demo approaches it.
    """
    from viden.camera import Intrinsics
    from viden.demofile.demo import Demo
    from viden.geometry import to_body

    rng = np.random.default_rng(seed)
    camera = Intrinsics.zed_mini(size, size)
    demos = []
    for k in range(n):
        t = np.arange(frames) / 10.0
        speed, curv = 0.8, (k - 1) * 0.1
        s = speed * t
        yaw = curv * s
        if abs(curv) < 1e-9:
            x, y = s, np.zeros_like(s)
        else:
            x, y = np.sin(yaw) / curv, (1 - np.cos(yaw)) / curv
        pose = np.stack([x, y, yaw], -1)
        goal_world = np.array([x[-1] + np.cos(yaw[-1]), y[-1] + np.sin(yaw[-1])])
        target = to_body(pose, goal_world[None]).astype(np.float32)
        explore = k == n - 1
        visible = np.zeros(frames, bool) if explore else rng.random(frames) > 0.2
        target[~visible] = np.nan
        wall = np.clip(s[-1] + 2.0 - s, 0.5, 9.0)
        depth = np.broadcast_to(wall[:, None, None], (frames, size, size)).astype(np.float32).copy()
        depth += rng.normal(0, 0.01, depth.shape).astype(np.float32)
        depth[:, :2, :2] = 0.0  # a few invalid pixels
        demos.append(
            Demo(
                f"demo_{k:03d}",
                depth,
                pose,
                target,
                visible,
                t.astype(np.float64),
                task="explore" if explore else "target",
                environment="test",
                source="fixture",
            )
        )
    return camera, demos


@pytest.fixture
def tiny_demo_file(tmp_path: Path) -> Path:
    """A demo file with 4 tiny demos (60 frames of 32x32 depth at 10 Hz) written to tmp_path."""
    from viden.demofile.file import write_demos

    camera, demos = make_tiny_demos()
    path = tmp_path / "tiny.h5"
    write_demos(path, demos, camera=camera, rate_hz=10.0, source="fixture")
    return path


def compose_config(config_name: str, overrides: list[str], output_dir: Path):
    """Composes ``conf/<config_name>.yaml`` as Hydra would for a run whose folder is ``output_dir``."""
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=overrides, return_hydra_config=True)
    with open_dict(cfg):
        cfg.hydra.runtime.output_dir = str(output_dir)
        cfg.hydra.job.num = 0
    HydraConfig.instance().set_config(cfg)
    return cfg


@pytest.fixture
def in_process(monkeypatch):
    """``in_process(func, *overrides) -> exit code``: a ``viden.apps`` main (``train_main``, ``eval_main``, ...)
    run in this process as its console script would run it, with the logging set-up Hydra installs taken back
    afterwards."""
    import logging
    import sys

    import viden.apps

    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level

    def run(func: str, *overrides: str) -> int:
        monkeypatch.setattr(sys, "argv", ["viden-app", *overrides])
        try:
            getattr(viden.apps, func)()
        except SystemExit as e:
            return int(e.code or 0)
        return 0

    yield run
    for h in root.handlers:
        if h not in handlers:
            h.close()
    root.handlers[:], root.level = handlers, level
