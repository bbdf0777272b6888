"""Loading checkpoints from anywhere: only viden classes are built, and every bad file gets one clear error."""

from __future__ import annotations

import sys

import pytest
import torch

from viden.data.normalize import Normalizer
from viden.evaluation.policies import check_runnable, checkpoint_config
from viden.models.io import CheckpointError, load_policy, save_policy
from viden.trusted import UntrustedConfigError

NORMALIZER_CFG = {"_target_": "viden.data.normalize.Normalizer"}  # the smallest allowed module


def _checkpoint(path, model_cfg):
    """A save_policy checkpoint of a normaliser (tiny) whose stored model config is ``model_cfg``."""
    return save_policy(path, Normalizer(), model_cfg, {"seed": 0})


def test_an_allowed_config_loads(tmp_path):
    policy, config = load_policy(_checkpoint(tmp_path / "ok.ckpt", NORMALIZER_CFG))
    assert isinstance(policy, Normalizer) and config == {"seed": 0}


@pytest.fixture
def canary(tmp_path, monkeypatch):
    """A module that, if ever imported, writes ``imported.txt``: the proof that a loader imported it."""
    (tmp_path / "canary_mod.py").write_text(
        f"open({str(tmp_path / 'imported.txt')!r}, 'w').write('ran')\ndef build(**kw):\n    return None\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path / "imported.txt"
    sys.modules.pop("canary_mod", None)


@pytest.mark.parametrize(
    ("model_cfg", "field"),
    [
        ({"_target_": "builtins.open", "file": "{victim}", "mode": "w"}, "viden.model_cfg._target_"),
        ({"_target_": "os.makedirs", "name": "{victim}"}, "viden.model_cfg._target_"),
        (  # an allowed policy whose nested config names something else
            {"_target_": "viden.models.viden.ViDEN", "config": {"_target_": "shutil.copyfile", "dst": "{victim}"}},
            "viden.model_cfg.config._target_",
        ),
        ({"_target_": "canary_mod.build"}, "viden.model_cfg._target_"),
        ({"_target_": "viden.data.normalize.Normalizer", "speed": "${oc.env:HOME}"}, "viden.model_cfg.speed"),
    ],
)
def test_a_checkpoint_naming_a_foreign_target_is_refused_and_runs_nothing(tmp_path, canary, model_cfg, field):
    victim = tmp_path / "victim"
    planted = {"victim": str(victim)}

    def fill(v):
        return {k: fill(x) for k, x in v.items()} if isinstance(v, dict) else planted.get(v.strip("{}"), v)

    cfg = fill(model_cfg)
    ckpt = _checkpoint(tmp_path / "planted.ckpt", cfg)
    with pytest.raises(UntrustedConfigError) as e:
        load_policy(ckpt)
    assert str(e.value).startswith(f"{ckpt}: {field} = ")
    with pytest.raises(UntrustedConfigError, match=r"refused|interpolation"):
        check_runnable(str(ckpt), checkpoint_config(str(ckpt)))  # what eval.py does before any trial
    assert not victim.exists() and not canary.exists() and "canary_mod" not in sys.modules


def _bad_files(tmp_path):
    good = _checkpoint(tmp_path / "good.ckpt", NORMALIZER_CFG).read_bytes()
    (tmp_path / "truncated.ckpt").write_bytes(good[: len(good) // 2])
    (tmp_path / "empty.ckpt").write_bytes(b"")
    (tmp_path / "notes.ckpt").write_text("not a checkpoint\n")
    (tmp_path / "folder.ckpt").mkdir()
    torch.save({"state_dict": {}}, tmp_path / "lightning_only.ckpt")
    torch.save({"state_dict": {}, "viden": {"format": 1}}, tmp_path / "no_model_cfg.ckpt")
    torch.save({"viden": {"format": 1, "model_cfg": NORMALIZER_CFG, "config": {}}}, tmp_path / "no_weights.ckpt")


@pytest.mark.parametrize(
    ("name", "needle"),
    [
        ("missing.ckpt", "no such checkpoint file"),
        ("folder.ckpt", "is a folder, expected a checkpoint file"),
        ("empty.ckpt", "is empty (0 bytes)"),
        ("truncated.ckpt", "not a readable torch checkpoint"),
        ("notes.ckpt", "not a readable torch checkpoint"),
        ("lightning_only.ckpt", "not a viden checkpoint: entry 'viden' with format 1 expected, found format None"),
        ("no_model_cfg.ckpt", "viden.model_cfg = None, expected the policy's config with a _target_"),
        ("no_weights.ckpt", "'state_dict' and viden.weights_prefix missing"),
    ],
)
def test_a_bad_checkpoint_file_gets_one_error_naming_it(tmp_path, name, needle):
    _bad_files(tmp_path)
    path = tmp_path / name
    for load in (load_policy, checkpoint_config):  # deploy.py / replay / eval's export; eval's table labels
        with pytest.raises(CheckpointError) as e:
            load(path)
        assert str(e.value).startswith(f"{path}: ") and needle in str(e.value)


def test_weights_that_do_not_fit_the_config_name_the_file(tmp_path):
    state = {"policy.beta_min": torch.zeros(5)}  # the normaliser's buffers are (2,)
    meta = {"format": 1, "model_cfg": NORMALIZER_CFG, "config": {}, "weights_prefix": "policy.", "ema_prefix": None}
    torch.save({"state_dict": state, "viden": meta}, tmp_path / "misfit.ckpt")
    with pytest.raises(CheckpointError, match=r"misfit\.ckpt: the weights do not fit viden\.model_cfg"):
        load_policy(tmp_path / "misfit.ckpt")


def test_a_checkpoint_whose_config_shares_a_list_nine_deep_is_refused_at_once(tmp_path):
    """A list holding the same list ten times, nested 9 deep: 10^9 values to walk in a few hundred bytes."""
    shared: list = [0.0]
    for _ in range(9):
        shared = [shared] * 10
    for field, model_cfg, config in (
        ("viden.model_cfg", {**NORMALIZER_CFG, "beta_min": shared}, {"seed": 0}),
        ("viden.config", NORMALIZER_CFG, {"data": {"path": shared}}),
    ):
        ckpt = save_policy(tmp_path / "bomb.ckpt", Normalizer(), model_cfg, config)
        with pytest.raises(CheckpointError) as e:
            load_policy(ckpt)
        assert str(e.value) == (
            f"{ckpt}: {field} holds more than 100000 values (lists or mappings repeated by reference count each "
            "time); refused as too large to be a config, nothing was imported"
        )


def test_the_allowlist_walk_is_bounded_in_size_and_depth():
    from viden.trusted import POLICIES, check_config

    deep: list = []
    for _ in range(40):
        deep = [deep]
    with pytest.raises(UntrustedConfigError, match=r"^f\.ckpt: x(\[0\]){31} is nested more than 32 levels deep"):
        check_config({"x": deep}, POLICIES, "f.ckpt")
    check_config({"_target_": "viden.data.normalize.Normalizer", "beta_min": [[0.0] * 10] * 100}, POLICIES, "f.ckpt")
