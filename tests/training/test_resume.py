"""``resume=true``: a finished run is not trained again, a killed one continues from its last.ckpt, and a folder of
another configuration is refused without touching it."""

from __future__ import annotations

import contextlib
import json

import pytest
import torch
from omegaconf import open_dict

from viden.training.train import RUN_RECORD, train


def test_a_finished_run_records_itself_and_is_not_trained_again(
    tiny_demo_file, tmp_path, compose_train, tiny_overrides
):
    overrides = tiny_overrides(tiny_demo_file, "viden", "logger=none")
    metrics, _ = train(compose_train(tmp_path, overrides))
    record = json.loads((tmp_path / "run" / RUN_RECORD).read_text())
    assert record["finished"] is True and len(record["key"]) == 64
    assert record["code"]["viden"] and record["last_ckpt"].endswith("last.ckpt")
    assert record["metrics"]["val/ade"] == pytest.approx(metrics["val/ade"])
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    before = last.read_bytes()

    again, objects = train(compose_train(tmp_path, [*overrides, "resume=true"]))
    assert objects["skipped"] is True and again["val/ade"] == pytest.approx(metrics["val/ade"])
    assert last.read_bytes() == before  # nothing trained, nothing written


def test_a_killed_run_continues_from_its_last_checkpoint(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    from tests.training.test_checkpoints import StopAt

    overrides = tiny_overrides(tiny_demo_file, "viden", "logger=none")
    cfg = compose_train(tmp_path, [*overrides, "callbacks.last.every_n_train_steps=100"])  # only the stop writes
    with open_dict(cfg):  # a watcher of the run: not part of its key
        cfg.callbacks.stop = {"_target_": f"{StopAt.__module__}.StopAt", "step": 2}
    with contextlib.suppress(KeyboardInterrupt, SystemExit):
        train(cfg)
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    assert torch.load(last, weights_only=True)["global_step"] == 2
    assert json.loads((tmp_path / "run" / RUN_RECORD).read_text())["finished"] is False

    _, objects = train(compose_train(tmp_path, [*overrides, "resume=true"]))
    assert objects["trainer"].global_step == 6  # 2 epochs x 3 steps in all: 4 more, not 6
    assert torch.load(last, weights_only=True)["global_step"] == 6
    assert json.loads((tmp_path / "run" / RUN_RECORD).read_text())["finished"] is True


def test_resume_refuses_a_folder_of_another_configuration(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    train(compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", "logger=none", "trainer.max_steps=2")))
    record = (tmp_path / "run" / RUN_RECORD).read_bytes()
    last = (tmp_path / "run" / "checkpoints" / "last.ckpt").read_bytes()
    other = tiny_overrides(tiny_demo_file, "viden", "logger=none", "trainer.max_steps=3", "resume=true")
    with pytest.raises(ValueError, match=r"run\.json: field 'key' is .* another run"):
        train(compose_train(tmp_path, other))
    assert (tmp_path / "run" / RUN_RECORD).read_bytes() == record
    assert (tmp_path / "run" / "checkpoints" / "last.ckpt").read_bytes() == last
    with pytest.raises(ValueError, match="checkpoint=<ckpt> or resume=true, not both"):
        train(compose_train(tmp_path, [*other, "checkpoint=x.ckpt"]))


def test_resume_refuses_a_checkpoint_without_its_record(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    (tmp_path / "run" / "checkpoints" / "last.ckpt").write_bytes(b"someone's checkpoint")
    with pytest.raises(ValueError, match=r"holds last\.ckpt but no run\.json"):
        train(compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", "logger=none", "resume=true")))
    assert (tmp_path / "run" / "checkpoints" / "last.ckpt").read_bytes() == b"someone's checkpoint"
