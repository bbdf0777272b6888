"""Every experiment x model composes and builds; trainer configs point at the right Lightning pieces."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra.utils import instantiate

NAMES = ("viden", "viden_simplified", "viden_no_target", "bc_convmlp", "vint_relative", "viden_m")


@pytest.mark.parametrize("experiment", ["tiny", "quick", "paper"])
def test_every_model_builds(experiment, compose_train, tmp_path):
    for name in NAMES:
        cfg = compose_train(tmp_path, [f"model={name}", f"experiment={experiment}", "data=h5", "data.path=x.h5"])
        policy = instantiate(cfg.model, _convert_="all")
        assert policy.config.context == cfg.data.context and policy.config.image_size == tuple(cfg.data.image_size)
        assert callable(policy.compute_loss) and isinstance(policy.normalizer, torch.nn.Module)
    assert cfg.trainer.max_epochs == {"tiny": 2, "quick": 7, "paper": 30}[experiment]


def test_experiment_quick_is_experiment_cpu_stopped_at_1400_steps(compose_train, tmp_path):
    """make demo's experiment is experiment=cpu's run cut to 1,400 steps, the run docs/findings/quick-1400-steps.md
    measured as `experiment=cpu trainer.max_steps=1400`; the fine-tuning experiment keeps the settings its rows were
    measured with (batch 32, every window drawn alike, 4 whole epochs; its model is its checkpoint's)."""

    def cfg(*extra):
        return compose_train(tmp_path, ["data=h5", "data.path=x.h5", *extra])

    quick, cpu = cfg("experiment=quick"), cfg("experiment=cpu", "trainer.max_steps=1400")
    assert quick.trainer.max_steps == 1400 and cfg("experiment=cpu").trainer.max_steps == -1
    assert (quick.data.synth.n_demos, quick.data.batch_size, quick.model.config.goal_mask_prob) == (300, 64, 0.5)
    assert {k: quick[k] for k in ("data", "model", "module", "trainer", "diffusion", "size")} == {
        k: cpu[k] for k in ("data", "model", "module", "trainer", "diffusion", "size")
    }
    ft = cfg("experiment=finetune_indoor", "checkpoint=x.ckpt")
    assert (ft.data.synth.env, ft.data.explore_fraction, ft.finetune.replay) == ("indoor", 0.2, 0.5)
    assert (ft.data.synth.scene_start_prob, ft.data.synth.operator) == (0.5, "planner")
    assert cfg("experiment=finetune", "checkpoint=x.ckpt").finetune.replay == 0.0  # the generic fine-tune replays none
    assert (ft.data.batch_size, ft.data.turn_weight, ft.trainer.max_steps, ft.trainer.max_epochs) == (32, 0.0, -1, 4)
    # synthesized, its file is named by the walks' starts and walker too (the name viden synth's curve files carry)
    sim = compose_train(tmp_path, ["experiment=finetune_indoor", "checkpoint=x.ckpt", "data.synth.n_demos=80"])
    assert Path(sim.data.path).name == "indoor_n80_k0.2_s1_start0.5_planner.h5" and sim.data.synthesize
    generic = compose_train(tmp_path, ["experiment=finetune", "checkpoint=x.ckpt", "data.synth.n_demos=80"])
    assert Path(generic.data.path).name == "indoor_n80_k0.2_s1.h5"


def test_variants_are_overrides_of_viden(compose_train, tmp_path):
    def model(name):
        return compose_train(tmp_path, [f"model={name}", "data=h5", "data.path=x.h5"]).model.config

    base, simple, blind = model("viden"), model("viden_simplified"), model("viden_no_target")
    assert (base.use_memory, base.goal_mask_prob, base.target_dropout) == (True, 0.7, 0.5)
    assert (simple.use_memory, simple.goal_mask_prob, simple.target_dropout) == (False, 0.5, 0.0)
    assert (blind.use_target, blind.use_memory) == (False, False)
    assert base.token_dim == simple.token_dim == 256


def test_experiment_cpu_trains_the_viden_with_three_simplified_settings(compose_train, tmp_path):
    """experiment=cpu picks model=viden_cpu (memory kept; kappa 0, p_m 0.5, no target dropout); a model= choice
    on the command line still wins, so the Table I sweep under experiment=cpu trains the paper's ViDEN settings."""

    def cfg(*extra):
        return compose_train(tmp_path, ["experiment=cpu", "data=h5", "data.path=x.h5", *extra])

    ours, paper, simple = cfg(), cfg("model=viden"), cfg("model=viden_simplified")
    for c, want in [(ours, (True, 0.5, 0.0, 0.0)), (paper, (True, 0.7, 0.5, 0.2)), (simple, (False, 0.5, 0.0, 0.0))]:
        m = c.model.config
        assert (m.use_memory, m.goal_mask_prob, m.target_dropout, c.data.explore_fraction) == want
    assert ours.model.config.token_dim == paper.model.config.token_dim == 128  # experiment=quick's network
    # the measured run (simplified ViDEN with the memory token back) is experiment=cpu's configuration
    again = cfg("model=viden_simplified", "model.config.use_memory=true")
    assert again.model == ours.model and again.data == ours.data
    baseline = cfg("model=bc_convmlp")
    assert instantiate(baseline.model, _convert_="all").config.context == baseline.data.context


def test_trainer_configs(compose_train, tmp_path):
    ddp = compose_train(tmp_path, ["trainer=ddp", "data=h5", "data.path=x.h5"]).trainer
    assert ddp.strategy._target_ == "lightning.pytorch.strategies.DDPStrategy" and ddp.sync_batchnorm
    cpu = compose_train(tmp_path, ["trainer=cpu", "data=h5", "data.path=x.h5"]).trainer
    trainer = instantiate(cpu, logger=False, enable_checkpointing=False)
    assert trainer.gradient_clip_val == 1.0 and trainer.max_epochs == 30


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "trainer.max_epochs=abc",
            "trainer.max_epochs = 'abc' (str), expected int or None (lightning.pytorch.Trainer)",
        ),
        ("data.batch_size=1.5", "data.batch_size = 1.5 (float), expected int (viden.data.datamodule.DemoDataModule)"),
        (
            "model.config.dropout=none",
            "model.config.dropout = 'none' (str), expected float (viden.models.viden.VidenConfig)",
        ),
    ],
)
def test_a_mistyped_override_names_its_key_before_anything_runs(
    override, message, tiny_demo_file, tmp_path, compose_train, tiny_overrides
):
    from viden.training.train import train

    cfg = compose_train(tmp_path, tiny_overrides(tiny_demo_file, "viden", override))
    with pytest.raises(ValueError) as e:
        train(cfg)
    assert str(e.value) == message and not (tmp_path / "run" / "checkpoints").exists()


def test_viden_m_is_experiment_cpus_viden_with_the_memory_inputs_its_data_computes_too(compose_train, tmp_path):
    def cfg(*extra):
        return compose_train(tmp_path, ["data=h5", "data.path=x.h5", "experiment=quick", *extra])

    m, base = cfg("model=viden_m"), cfg()
    assert m.data.memory == m.model.config.memory_inputs and base.data.memory is None
    assert (m.model.config.memory_inputs.memory_s, m.model.config.memory_inputs.grid.cell) == (6.0, 0.25)
    assert {k: v for k, v in m.model.config.items() if k not in ("memory_inputs", "raster_channels")} == dict(
        base.model.config
    )
    short = cfg("model=viden_m", "model.config.memory_inputs.memory_s=1.0")
    assert short.data.memory.memory_s == 1.0  # an ablation changes the windows' memory with the model's
    policy = instantiate(m.model, _convert_="all")
    assert policy.config.memory_inputs.grid.shape == (32, 32) and policy.config.n_tokens == m.data.context + 5
