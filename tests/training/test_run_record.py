"""What a training run reports when it ends (one summary line) and records in its checkpoints and artifacts: the
demo file, its frame rate and camera, the context spacing, viden's version and commit. Trained on a 20 Hz file,
its runner takes 20 Hz and refuses a 10 Hz stream."""

from __future__ import annotations

import contextlib
import hashlib
import io
import logging
import re
from dataclasses import replace
from pathlib import Path

import pytest
import torch
import yaml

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
    disabled, logger.disabled = logger.disabled, False  # a logging config applied by an earlier test may disable it
    muted = logging.root.manager.disable  # and logging.disable() may mute INFO everywhere
    logging.disable(logging.NOTSET)
    stdout = io.StringIO()
    try:
        with contextlib.redirect_stdout(stdout):
            metrics, objects = train(cfg)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.disabled = disabled
        logging.disable(muted)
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


def test_the_checkpoint_records_what_it_was_trained_on(run):
    import viden
    from viden.camera import Intrinsics

    ckpt = torch.load(run["folder"] / "checkpoints" / "last.ckpt", weights_only=True)
    record = ckpt["viden"]["config"]["trained_on"]
    digest = hashlib.sha256(run["demo_file"].read_bytes()).hexdigest()
    camera = Intrinsics.zed_mini(32, 32).to_dict()  # make_tiny_demos' depth frames
    assert record["demo_files"] == [
        {"name": "walks_20hz.h5", "sha256": digest, "rate_hz": RATE_HZ, "camera": camera, "source": "fixture",
         "camera_height": None}  # make_tiny_demos records no camera height
    ]  # fmt: skip
    assert (record["rate_hz"], record["camera"], record["context"], record["spacing"]) == (RATE_HZ, camera, 2, 1)
    assert record["version"] == viden.__version__
    assert record["git_commit"] is None or re.fullmatch(r"[0-9a-f]{40}", record["git_commit"])


def test_the_runner_takes_the_recorded_rate_and_refuses_a_slower_stream(run):
    from viden.deploy.runner import PolicyRunner
    from viden.sim.robots import get_robot

    ckpt, go2 = run["folder"] / "checkpoints" / "last.ckpt", get_robot("go2")
    runner = PolicyRunner.from_checkpoint(ckpt, robot=go2)
    assert runner.settings.rate_hz == RATE_HZ and runner.settings.beta == pytest.approx(go2.max_lin / RATE_HZ)
    with pytest.raises(ValueError) as e:
        PolicyRunner.from_checkpoint(ckpt, robot=go2, settings={"stream_rate_hz": 10.0})
    assert "stream gives 10 Hz frames, but the policy was trained on 20 Hz demonstrations" in str(e.value)


def test_the_exported_artifact_carries_the_record(run, tmp_path):
    from tests.conftest import compose_config
    from viden.deploy.export import deploy

    ckpt = run["folder"] / "checkpoints" / "last.ckpt"
    out = tmp_path / "artifact"
    deploy(compose_config("deploy", [f"checkpoint={ckpt}", f"out={out}", "formats=[torchscript]"], tmp_path))
    manifest = yaml.safe_load((out / "runner.yaml").read_text())
    stored = torch.load(ckpt, weights_only=True)["viden"]["config"]["trained_on"]
    assert manifest["trained_on"] == stored and manifest["settings"]["rate_hz"] == RATE_HZ
    robot_at_10hz = [f"checkpoint={ckpt}", f"out={tmp_path / 'refused'}", "formats=[torchscript]",
                     "runner.stream_rate_hz=10"]  # fmt: skip
    with pytest.raises(ValueError, match="the stream gives 10 Hz frames, but the policy was trained on 20 Hz"):
        deploy(compose_config("deploy", robot_at_10hz, tmp_path))
    assert not (tmp_path / "refused").exists()  # refused before anything is written
