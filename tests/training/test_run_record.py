"""What a training run reports when it ends: one summary line (run folder, checkpoints, best val/ade)."""

from __future__ import annotations

import contextlib
import io
import logging
from dataclasses import replace
from pathlib import Path

import pytest

RATE_HZ = 20.0  # not the project's 10 Hz, so that what a run records cannot be a default


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> dict:
    """``train(cfg)`` at ``experiment=tiny`` on a 20 Hz demo file, with its stdout and log records captured."""
    from tests.conftest import compose_config, make_tiny_demos
    from viden.demofile.file import write_demos
    from viden.training.train import train

    tmp = tmp_path_factory.mktemp("record")
    camera, demos = make_tiny_demos()
    demos = [replace(d, stamp=d.stamp * 10.0 / RATE_HZ) for d in demos]
    demo_file = tmp / "walks_20hz.h5"
    write_demos(demo_file, demos, camera=camera, rate_hz=RATE_HZ, source="fixture")
    overrides = ["model=viden", "experiment=tiny", "data=h5", f"data.path={demo_file}", "logger=none"]
    cfg = compose_config("train", overrides, tmp / "run")
    records: list[logging.LogRecord] = []
    handler = logging.Handler()
    handler.emit = records.append
    logger = logging.getLogger("viden.training.train")
    logger.addHandler(handler)
    level, logger.level = logger.level, logging.INFO
    stdout = io.StringIO()
    try:
        with contextlib.redirect_stdout(stdout):
            metrics, objects = train(cfg)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    return {"metrics": metrics, "objects": objects, "stdout": stdout.getvalue(), "records": records,
            "folder": tmp / "run", "demo_file": demo_file}  # fmt: skip


def test_a_run_ends_with_one_summary_line(run):
    folder: Path = run["folder"]
    best = run["objects"]["best_ckpt"]
    assert Path(best).parent == folder / "checkpoints" and Path(best).name.startswith("best_epoch")
    ade = run["metrics"]["best_val_ade"]
    line = (
        f"train finished: run folder {folder}, best checkpoint {best} (val/ade {ade:.4f} m), "
        f"last checkpoint {folder / 'checkpoints' / 'last.ckpt'}"
    )
    assert run["objects"]["summary"] == line
    assert run["stdout"].splitlines().count(line) == 1 and run["stdout"].splitlines()[-1] == line
    assert [r.getMessage() for r in run["records"]].count(line) == 1
