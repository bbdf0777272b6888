"""experiment=finetune: the start checkpoint's model, windows and normaliser, replay of its demos, and refusals."""

from __future__ import annotations

import pytest
import torch

from viden.demofile.file import DemoFile
from viden.training.train import train


def _parent(tmp_path, compose_train, tiny_overrides, demo_file, model="viden", *more):
    more = ("logger=none", "trainer.max_steps=2", *more)
    train(compose_train(tmp_path / "parent", tiny_overrides(demo_file, model, *more)))
    return tmp_path / "parent" / "run" / "checkpoints" / "last.ckpt"


@pytest.fixture(scope="module")
def start(tmp_path_factory):
    """A tiny ViDEN trained 2 steps on its own tiny demo file: (demo file, its last.ckpt)."""
    from tests.training.conftest import tiny_start

    return tiny_start(tmp_path_factory.mktemp("start"))


def _finetune(demo_file, start, *more):
    """experiment=finetune on a demo file named by the user (data=sim stays the data group, as on the command
    line), one step, nothing learned (lr 0)."""
    return [
        "experiment=finetune", f"checkpoint={start}", f"data.path={demo_file}", "logger=none",
        "trainer.max_steps=1", "module.optimizer.lr=0.0", "data.cache=false", *more,
    ]  # fmt: skip


def test_experiment_finetune_starts_from_the_checkpoint_with_its_model_and_windows(
    tiny_demo_file, tmp_path, compose_train, tiny_overrides
):
    from viden.models.baselines import BCConvMLP
    from viden.models.io import load_policy

    start = _parent(tmp_path, compose_train, tiny_overrides, tiny_demo_file, "bc_convmlp", "data.context=1")
    before = tiny_demo_file.read_bytes()
    cfg = compose_train(tmp_path / "ft", _finetune(tiny_demo_file, start, "model=viden", "data.context=3"))
    _, objects = train(cfg)
    assert isinstance(objects["policy"], BCConvMLP)  # the checkpoint's model, not model=viden
    assert objects["datamodule"].window.context == 1  # its windows, not data.context=3
    assert objects["datamodule"].synthesize is False  # data.path named on the command line: never written
    assert tiny_demo_file.read_bytes() == before
    pretrained, _ = load_policy(start)
    for (k, a), b in zip(objects["policy"].state_dict().items(), pretrained.state_dict().values()):
        if "running_" not in k and "num_batches" not in k:  # batch norm's statistics move in a training step
            torch.testing.assert_close(a, b, msg=k)  # lr = 0: the start's EMA weights and normaliser
    last = torch.load(objects["last_ckpt"], weights_only=True)
    assert last["global_step"] == 1  # a new run of one step, not the start's step count continued
    config = last["viden"]["config"]
    assert config["finetuned_from"]["checkpoint"] == str(start)
    assert config["checkpoint"] is None and config["model_name"] == "bc_convmlp"
    assert last["viden"]["model_cfg"]["_target_"].endswith("BCConvMLP")


def test_two_different_start_checkpoints_are_refused(start, tmp_path, compose_train):
    from viden.errors import ConfigError

    demo_file, ckpt = start
    cfg = compose_train(tmp_path / "ft", _finetune(demo_file, ckpt, f"finetune.checkpoint={tmp_path / 'x.ckpt'}"))
    with pytest.raises(ConfigError, match=r"checkpoint=.*last\.ckpt and finetune\.checkpoint=.*x\.ckpt both name"):
        train(cfg)


def test_a_finetune_without_a_start_is_refused(tiny_demo_file, tmp_path, compose_train):
    from viden.errors import ConfigError

    overrides = [o for o in _finetune(tiny_demo_file, "x") if not o.startswith("checkpoint=")]
    with pytest.raises(ConfigError, match=r"no checkpoint to start from: give checkpoint="):
        train(compose_train(tmp_path / "ft", overrides))


def test_replay_draws_its_share_from_the_checkpoints_own_demos(start, tmp_path, compose_train):
    from tests.conftest import make_tiny_demos
    from viden.demofile.file import write_demos

    demo_file, start = start
    camera, demos = make_tiny_demos(n=3, seed=1)
    new = tmp_path / "new.h5"
    write_demos(new, demos, camera=camera, rate_hz=10.0, source="fixture")
    _, objects = train(compose_train(tmp_path / "ft", _finetune(new, start, "finetune.replay=0.25")))
    dm = objects["datamodule"]
    assert dm.replay_paths == [demo_file] and dm.replay_share == 0.25
    replayed = dm.replayed()
    n_new = int((~replayed).sum())
    assert 0 < n_new < len(replayed)
    sampler = dm.train_dataloader().sampler
    assert sampler.num_samples == round(n_new / 0.75)  # an epoch: the new windows' count, plus the replay's share
    weights = sampler.weights.double()
    assert float(weights[replayed].sum() / weights.sum()) == pytest.approx(0.25)
    assert all(i < len(dm.paths) for i, _ in dm.val_demos)  # validation on the new demos only
    files = objects["module"].run_config["trained_on"]
    assert [f["name"] for f in files["demo_files"]] == ["new.h5"]
    assert [f["name"] for f in files["replayed"]] == ["tiny.h5"]


def test_a_fine_tune_of_a_fine_tune_replays_everything_its_start_learned_from(start, tmp_path, compose_train):
    """A second round replays the first round's new demos and the files the first round replayed."""
    from tests.conftest import make_tiny_demos
    from viden.demofile.file import write_demos
    from viden.errors import ConfigError
    from viden.training.finetune import prepare_finetune

    demo_file, start = start
    rounds = []
    for k in (1, 2):
        camera, demos = make_tiny_demos(n=3, seed=k)
        rounds.append(tmp_path / f"round{k}.h5")
        write_demos(rounds[-1], demos, camera=camera, rate_hz=10.0, source="fixture")
    _, first = train(compose_train(tmp_path / "r1", _finetune(rounds[0], start, "finetune.replay=0.5")))
    cfg = compose_train(tmp_path / "r2", _finetune(rounds[1], first["last_ckpt"], "finetune.replay=0.5"))
    prepare_finetune(cfg)
    assert list(cfg.data.replay) == [str(rounds[0]), str(demo_file)]
    rounds[0].unlink()
    cfg = compose_train(tmp_path / "r3", _finetune(rounds[1], first["last_ckpt"], "finetune.replay=0.5"))
    with pytest.raises(ConfigError, match=r"round1\.h5 \(its data\.path\) is not there"):
        prepare_finetune(cfg)
    demo_file.rename(tmp_path / "moved.h5")
    write_demos(rounds[0], demos, camera=camera, rate_hz=10.0, source="fixture")
    cfg = compose_train(tmp_path / "r4", _finetune(rounds[1], first["last_ckpt"], "finetune.replay=0.5"))
    try:
        with pytest.raises(ConfigError, match=r"tiny\.h5 \(which it replayed\) is not there"):
            prepare_finetune(cfg)
    finally:
        (tmp_path / "moved.h5").rename(demo_file)  # the module's start checkpoint keeps its demo file


def test_viden_info_tells_what_a_checkpoint_was_fine_tuned_from_and_on(start, tmp_path, compose_train, capsys):
    import json

    from viden.cli import main
    from viden.deploy.artifact import sha256

    demo_file, ckpt = start
    _, objects = train(compose_train(tmp_path / "ft", _finetune(demo_file, ckpt, "finetune.replay=0.5")))
    capsys.readouterr()
    assert main(["info", objects["last_ckpt"], "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["model"], s["global_step"]) == ("viden", 1) and s["parameters"] > 0
    assert [f["name"] for f in s["demo_files"]] == [f["name"] for f in s["replayed"]] == ["tiny.h5"]
    assert s["finetuned_from"]["checkpoint"] == str(ckpt) and s["finetuned_from"]["sha256"] == sha256(ckpt)
    assert main(["info", objects["last_ckpt"]]) == 0
    out = capsys.readouterr().out
    assert f"fine-tuned from: {ckpt} ({sha256(ckpt)[:12]})" in out and "replayed: tiny.h5 (" in out
    (tmp_path / "empty.ckpt").write_bytes(b"")
    assert main(["info", str(tmp_path / "empty.ckpt")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "empty.ckpt: is empty (0 bytes)" in err


def test_replay_of_a_demo_file_that_moved_is_refused_naming_it(tiny_demo_file, tmp_path, compose_train, tiny_overrides):
    from viden.errors import ConfigError

    start = _parent(tmp_path, compose_train, tiny_overrides, tiny_demo_file)
    moved = tmp_path / "moved.h5"
    tiny_demo_file.rename(moved)
    cfg = compose_train(tmp_path / "ft", _finetune(moved, start, "finetune.replay=0.5"))
    with pytest.raises(ConfigError, match=r"finetune\.replay .*tiny\.h5 \(its data\.path\) is not there"):
        train(cfg)
    assert not list((tmp_path / "ft").rglob("*.ckpt"))


@pytest.mark.parametrize("share", [1.0, -0.1, "half"])
def test_a_replay_share_outside_0_1_is_refused(start, tmp_path, compose_train, share):
    from viden.errors import ConfigError

    demo_file, ckpt = start
    with pytest.raises(ConfigError, match=rf"finetune\.replay is {share}, expected a share of the windows in \[0, 1\)"):
        train(compose_train(tmp_path / "ft", _finetune(demo_file, ckpt, f"finetune.replay={share}")))


@pytest.mark.parametrize("refit", [False, True])
def test_the_normaliser_is_the_starts_unless_refit(start, tmp_path, compose_train, refit):
    from tests.conftest import make_tiny_demos
    from viden.demofile.file import write_demos
    from viden.models.io import load_policy

    _, ckpt = start
    camera, demos = make_tiny_demos(n=3, seed=2)
    for d in demos:  # walks of twice the speed: another range of displacements than the start's demos
        d.pose[:, :2] *= 2.0
    new = tmp_path / "fast.h5"
    write_demos(new, demos, camera=camera, rate_hz=10.0, source="fixture")
    more = [f"finetune.refit_normalizer={str(refit).lower()}"]
    _, objects = train(compose_train(tmp_path / "ft", _finetune(new, ckpt, *more)))
    fitted, kept = objects["datamodule"].normalizer, load_policy(ckpt)[0].normalizer
    assert not torch.allclose(fitted.beta_max, kept.beta_max)
    want = fitted if refit else kept
    for policy in (objects["policy"], objects["module"].ema_policy):
        torch.testing.assert_close(policy.normalizer.beta_max, want.beta_max)
        torch.testing.assert_close(policy.normalizer.beta_min, want.beta_min)


def test_demos_held_at_another_camera_height_are_refused_naming_both(tmp_path, compose_train, tiny_overrides):
    """Demos record where their camera was held (synthesized ones: camera_height per demo); a fine-tune on demos
    from another carrier is refused before training, naming both heights and both files."""
    from tests.conftest import make_tiny_demos
    from viden.demofile.file import write_demos
    from viden.errors import ConfigError

    def demo_file(name, height):
        camera, demos = make_tiny_demos()
        for d in demos:
            d.attrs["camera_height"] = height
        write_demos(tmp_path / name, demos, camera=camera, rate_hz=10.0, source="fixture")
        return tmp_path / name

    start = _parent(tmp_path, compose_train, tiny_overrides, demo_file("low.h5", 0.4))
    cfg = compose_train(tmp_path / "ft", _finetune(demo_file("high.h5", 1.2), start))
    needle = r"camera 0\.40 m above the floor \(low\.h5\), data\.path's demos hold it at 1\.20 m \(high\.h5\)"
    with pytest.raises(ConfigError, match=needle):
        train(cfg)
    assert not list((tmp_path / "ft").rglob("*.ckpt"))


def test_the_camera_height_check_has_a_tolerance_and_skips_demos_without_heights():
    from viden.training.record import check_finetune_data

    def record(*heights):
        return {"demo_files": [{"name": f"{i}.h5", "camera_height": h} for i, h in enumerate(heights)]}

    parent = {"checkpoint": "x.ckpt", "trained_on": record(0.35, 0.45)}  # 0.40 m on average
    check_finetune_data(parent, record(0.55))  # 0.15 m apart: the same carrier
    check_finetune_data(parent, record(None))  # an imported recording without heights
    with pytest.raises(ValueError, match=r"0\.40 m .* 0\.70 m"):
        check_finetune_data(parent, record(0.7))


def test_a_replayed_file_whose_bytes_changed_is_replayed_with_a_warning(caplog):
    import logging

    from viden.training.record import check_finetune_data

    parent = {"checkpoint": "x.ckpt", "trained_on": {"demo_files": [{"name": "a.h5", "sha256": "1111"}]}}
    new = {"demo_files": [{"name": "b.h5", "sha256": "2222"}]}
    with caplog.at_level(logging.WARNING, logger="viden.training.record"):
        check_finetune_data(parent, {**new, "replayed": [{"name": "a.h5", "sha256": "1111"}]})
        assert not caplog.records
        check_finetune_data(parent, {**new, "replayed": [{"name": "a.h5", "sha256": "3333"}]})
    assert [r.getMessage() for r in caplog.records] == [
        "finetune: replaying a.h5, whose bytes differ from the file x.ckpt was trained on"
    ]


def test_experiment_dagger_lets_the_start_drive_new_demos_written_into_the_runs_folder(start, tmp_path, compose_train):
    from viden.training.finetune import prepare_finetune

    demo_file, start = start
    cfg = compose_train(tmp_path, ["experiment=dagger", f"checkpoint={start}"])
    prepare_finetune(cfg)
    assert cfg.data.synth.student.checkpoint == str(start) and cfg.data.synth.n_demos == 150
    assert cfg.data.synth.student.start_prob == 1.0 and cfg.trainer.max_epochs == 3
    assert cfg.data.path == str(tmp_path / "run" / "student_demos.h5") and cfg.data.synthesize
    assert list(cfg.data.replay) == [str(demo_file)] and cfg.data.replay_share == 0.5


def test_a_dagger_round_trains_on_demos_its_start_drove(start, tmp_path, compose_train):
    _, start = start
    more = ["data.synth.n_demos=2", "data.synth.workers=1", "logger=none", "trainer.max_steps=2", "data.cache=false"]
    _, objects = train(compose_train(tmp_path, ["experiment=dagger", f"checkpoint={start}", *more]))
    made = tmp_path / "run" / "student_demos.h5"
    with DemoFile(made) as f:
        assert '"student"' in f.source and len(f) == 2
        assert any((~f.arrays(d)["demonstrated"]).any() for d in f.demo_ids)
    files = objects["module"].run_config["trained_on"]
    assert [f["name"] for f in files["demo_files"]] == ["student_demos.h5"]
    assert [f["name"] for f in files["replayed"]] == ["tiny.h5"]
