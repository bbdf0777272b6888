"""Resuming from last.ckpt, and loading checkpoints without Lightning."""

from __future__ import annotations

import contextlib
import subprocess
import sys

import lightning as L
import pytest
import torch
from omegaconf import OmegaConf, open_dict

from viden.training.train import train


def test_resume_continues_from_last_checkpoint(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    first = compose_train(tmp_path / "a", tiny_overrides(tiny_demo_file, "viden", "trainer.max_steps=4"))
    _, objects = train(first)
    assert objects["trainer"].global_step == 4
    last = tmp_path / "a" / "run" / "checkpoints" / "last.ckpt"
    assert torch.load(last, weights_only=True)["global_step"] == 4  # stopped in the middle of epoch 2
    second = compose_train(tmp_path / "b", tiny_overrides(tiny_demo_file, "viden", f"checkpoint={last}"))
    _, objects = train(second)
    assert objects["trainer"].global_step == 6  # 2 epochs x 3 steps in all, not 6 more
    assert int(objects["module"].ema.step) == 6  # EMA state restored and still counting
    resumed = torch.load(tmp_path / "b" / "run" / "checkpoints" / "last.ckpt", weights_only=True)
    assert resumed["global_step"] == 6 and resumed["epoch"] == 1
    assert resumed["lr_schedulers"][0]["last_epoch"] == 6


def test_checkpoint_loads_without_lightning(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    cfg = compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", "trainer.max_steps=2", "logger=none"))
    train(cfg)
    ckpt = tmp_path / "run" / "checkpoints" / "last.ckpt"
    code = (
        "import sys; from viden.models.io import load_policy; p, c = load_policy(sys.argv[1]); "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('lightning', 'pytorch_lightning') "
        "or m.startswith('viden.training') or m.startswith('viden.data.datamodule')]; "
        "assert not bad, bad; print(type(p).__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code, str(ckpt)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "ViDEN"


class StopAt(L.Callback):
    """Raises KeyboardInterrupt (as Ctrl-C would) once training reaches ``step`` optimizer steps."""

    def __init__(self, step: int):
        self.step = step

    def on_train_batch_end(self, trainer, *args, **kwargs):
        if trainer.global_step >= self.step:
            raise KeyboardInterrupt


def test_interrupt_leaves_last_checkpoint_where_it_stopped(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    more = ["callbacks.last.every_n_train_steps=100", "logger=none"]  # only the interrupt writes last.ckpt
    cfg = compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", *more))
    with open_dict(cfg):
        cfg.callbacks.stop = {"_target_": f"{__name__}.StopAt", "step": 2}
    with contextlib.suppress(KeyboardInterrupt, SystemExit):  # Lightning may re-raise or exit
        train(cfg)
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    assert torch.load(last, weights_only=True)["global_step"] == 2


def test_finetune_starts_from_ema_weights_and_normalizer(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    from viden.models.io import load_policy

    train(compose_train(tmp_path / "a", tiny_overrides(tiny_demo_file, "viden", "logger=none")))
    source = tmp_path / "a" / "run" / "checkpoints" / "last.ckpt"
    pretrained, _ = load_policy(source)
    with torch.no_grad():
        pretrained.normalizer.beta_max += 0.5  # as if fitted on other demos
    ckpt = torch.load(source, weights_only=True)
    ckpt["state_dict"].update({f"ema.ema_model.{k}": v for k, v in pretrained.state_dict().items()})
    torch.save(ckpt, tmp_path / "src.ckpt")
    init = f"+finetune.checkpoint={tmp_path / 'src.ckpt'}"
    more = ["logger=none", "trainer.max_steps=1", "module.optimizer.lr=0.0", init]
    _, objects = train(compose_train(tmp_path / "b", tiny_overrides(tiny_demo_file, "viden", *more)))
    for (k, a), b in zip(objects["policy"].state_dict().items(), pretrained.state_dict().values()):
        torch.testing.assert_close(a, b, msg=k)  # lr = 0: still the pretrained EMA weights and normaliser
    _, config = load_policy(objects["last_ckpt"])
    parent = load_policy(source)[1]
    from viden.deploy.artifact import sha256

    assert config["finetuned_from"] == {  # what it was fine-tuned from, and that one's demos
        "checkpoint": str(tmp_path / "src.ckpt"), "sha256": sha256(tmp_path / "src.ckpt"),
        "trained_on": parent["trained_on"],
    }  # fmt: skip
    assert config["trained_on"]["demo_files"][0]["name"] == "tiny.h5"  # and on what


@pytest.mark.parametrize(
    "change, needle",
    [
        ({"rate_hz": 15.0}, r"at 10 Hz \(tiny\.h5\), data\.path's demos are at 15 Hz \(other\.h5\)"),
        ({"fov": 60.0}, r"camera of 90\.0 x .* degrees \(tiny\.h5\), data\.path's demos on one of 60\.0 x"),
    ],
)
def test_a_finetune_on_demos_of_another_rate_or_camera_is_refused_before_training(
    tiny_demo_file, tmp_path, compose_train, tiny_overrides, change, needle
):
    from tests.conftest import make_tiny_demos
    from viden.camera import Intrinsics
    from viden.demofile.file import write_demos
    from viden.errors import ConfigError

    train(compose_train(tmp_path / "a", tiny_overrides(tiny_demo_file, "viden", "logger=none", "trainer.max_steps=1")))
    source = tmp_path / "a" / "run" / "checkpoints" / "last.ckpt"
    camera, demos = make_tiny_demos()
    if "fov" in change:
        camera = Intrinsics.from_fov(camera.width, camera.height, hfov_deg=change["fov"], vfov_deg=change["fov"])
    other = tmp_path / "other.h5"
    write_demos(other, demos, camera=camera, rate_hz=change.get("rate_hz", 10.0), source="fixture")
    more = ["logger=none", "trainer.max_steps=1", f"+finetune.checkpoint={source}"]
    with pytest.raises(ConfigError, match=needle):
        train(compose_train(tmp_path / "b", tiny_overrides(other, "viden", *more)))
    assert not list((tmp_path / "b").rglob("*.ckpt"))  # nothing trained, nothing written


def test_a_failed_resume_leaves_the_good_checkpoint_byte_identical(
    tiny_demo_file, tmp_path, compose_train, tiny_overrides
):
    from viden.training.callbacks import checkpoint_step

    more = ["trainer.max_steps=5", "logger=none"]
    train(compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", *more)))
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    before = last.read_bytes()
    assert checkpoint_step(last) == 5
    missing = tmp_path / "moved_away.h5"  # the resume's data fails while it is prepared
    resume = compose_train(tmp_path, tiny_overrides(missing, "viden", "logger=none", f"checkpoint={last}"))
    with pytest.raises(FileNotFoundError, match=r"moved_away\.h5"):
        train(resume)
    assert last.read_bytes() == before  # not replaced by a step-0 checkpoint


def test_a_new_run_in_a_folder_with_a_later_checkpoint_is_refused(
    tiny_demo_file, tmp_path, compose_train, tiny_overrides
):
    from viden.models.io import CheckpointError

    train(compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", "trainer.max_steps=2", "logger=none")))
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    before = last.read_bytes()
    with pytest.raises(CheckpointError) as e:  # the same hydra.run.dir, no checkpoint=: it would start at step 0
        train(compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", "logger=none")))
    assert str(e.value).startswith(f"{last}: holds step 2 and this run starts at step 0") and "checkpoint=" in str(
        e.value
    )
    assert last.read_bytes() == before


def test_the_interrupt_checkpoint_is_never_behind_the_one_on_disk_nor_written_before_training(tmp_path):
    from types import SimpleNamespace

    from viden.training.callbacks import CheckpointOnInterrupt
    from viden.training.module import NonFiniteLossError

    cb = CheckpointOnInterrupt(str(tmp_path))
    torch.save({"global_step": 5}, cb.path)
    saved = []
    single = SimpleNamespace(broadcast=lambda obj, src=0: obj)  # one process: rank 0's reading is its own
    trainer = SimpleNamespace(state=SimpleNamespace(fn="fit"), global_step=0, save_checkpoint=saved.append,
                              is_global_zero=True, strategy=single)  # fmt: skip
    cb.on_exception(trainer, None, FileNotFoundError("data"))  # before on_train_start: a failed resume / setup
    cb.on_train_start(trainer, None)
    trainer.global_step = 3
    cb.on_exception(trainer, None, KeyboardInterrupt())  # behind the file on disk
    trainer.global_step = 8
    cb.on_exception(trainer, None, NonFiniteLossError("nan"))  # diverged
    assert saved == []
    cb.on_exception(trainer, None, KeyboardInterrupt())
    assert saved == [cb.path]


class PoisonLabels(L.Callback):
    """Makes the labels of the batch at ``step`` NaN, as a demo file with NaN poses would."""

    def __init__(self, step: int):
        self.step = step

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        if trainer.global_step == self.step:
            batch["waypoints"].fill_(float("nan"))


def test_a_non_finite_loss_stops_training_with_a_clear_error(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    from viden.training.module import NonFiniteLossError

    cfg = compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", "logger=none"))
    with open_dict(cfg):
        cfg.callbacks.poison = {"_target_": f"{__name__}.PoisonLabels", "step": 2}
    with pytest.raises(NonFiniteLossError, match=r"train/loss is nan at step 2 \(epoch 0, batch 2\)"):
        train(cfg)
    ckpts = tmp_path / "run" / "checkpoints"
    assert sorted(p.name for p in ckpts.iterdir()) == ["last.ckpt"]  # no "best" of a NaN model
    last = torch.load(ckpts / "last.ckpt", weights_only=True)
    assert last["global_step"] == 2 and all(torch.isfinite(v).all() for v in last["state_dict"].values())


def test_resuming_with_another_model_names_the_checkpoint_and_the_field(tmp_path, compose_train, tiny_overrides):
    from viden.data.normalize import Normalizer
    from viden.models.io import CheckpointError, save_policy
    from viden.training.train import check_same_model

    cfg = compose_train(tmp_path, tiny_overrides(tmp_path / "unused.h5", "viden", "logger=none"))
    model_cfg = OmegaConf.to_container(cfg.model, resolve=True)
    ckpt = save_policy(tmp_path / "viden.ckpt", Normalizer(), model_cfg, {})
    check_same_model(ckpt, model_cfg)  # the same model: resumes
    resume = compose_train(tmp_path, tiny_overrides(tmp_path / "unused.h5", "bc_convmlp", f"checkpoint={ckpt}"))
    with pytest.raises(CheckpointError) as e:
        train(resume)
    assert str(e.value).startswith(
        f"{ckpt}: holds another model than this run builds: model._target_ is 'viden.models.viden.ViDEN' in the "
        "checkpoint and 'viden.models.baselines.BCConvMLP' here"
    )


def test_last_checkpoint_holds_the_final_step_when_the_run_ends_between_saves(
    tiny_demo_file, tmp_path, compose_train, tiny_overrides
):
    """last.ckpt is written every n steps; a run of 6 steps with n = 4 once ended with last.ckpt at step 4."""
    from viden.models.io import load_policy

    more = ["callbacks.last.every_n_train_steps=4", "trainer.max_steps=6", "logger=none"]
    _, objects = train(compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", *more)))
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    assert torch.load(last, weights_only=True)["global_step"] == 6
    saved = load_policy(last, ema=True)[0].state_dict()
    for k, v in objects["module"].ema_policy.state_dict().items():
        torch.testing.assert_close(saved[k], v, msg=k)  # the weights the run ended with
