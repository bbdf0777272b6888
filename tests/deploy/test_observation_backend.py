"""The runner's observation backend: policies with only the plain ``predict`` API (the regression baselines).

The runner keeps its context, memory and goal logic and hands the policy the observation dict of
``viden.keys`` assembled from its buffered frames. ViDEN run that way must equal its cached-token path,
which proves the assembled observation is the one the policy is trained on.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.deploy.conftest import BASELINES, baseline_cfg, tiny_baseline, tiny_policy, wall_depth
from tests.deploy.test_runner import drive
from viden import keys
from viden.deploy.backends import OBSERVATION_INPUTS
from viden.deploy.runner import PolicyRunner
from viden.deploy.settings import settings_from_config
from viden.deploy.torch_backends import ObservationBackend


@pytest.fixture(scope="module")
def settings(go2):
    return settings_from_config({}, tiny_policy().config, go2, max_frame_age=0.3, timeout_ms=1e6)


def test_viden_through_the_observation_backend_equals_the_cached_path(settings):
    """Same frames, targets, odometry (memory moving, absent at first) and noise: the same actions."""
    policy = tiny_policy()
    cached = drive(PolicyRunner.from_policy(policy, settings, seed=1))
    runner = PolicyRunner(ObservationBackend(policy, settings.num_steps), settings, seed=1)
    assert runner.observes and not runner.cache_features
    observed = drive(runner)
    assert [o.goal_mask for o in observed] == [o.goal_mask for o in cached]
    for a, b in zip(cached, observed):
        assert a.reason == b.reason == "ok"
        np.testing.assert_allclose(b.action, a.action, atol=1e-5)
        np.testing.assert_allclose(b.full, a.full, atol=1e-5)


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_a_baseline_step_is_predict_on_the_assembled_observation(name, settings):
    """Second frame, target seen then lost: context = [f0, f0, f1], memory = f0, goal from the memory."""
    policy = tiny_baseline(name)
    runner = PolicyRunner.from_policy(policy, settings)
    assert isinstance(runner.backend, ObservationBackend) and runner.backend.planner_inputs == OBSERVATION_INPUTS
    first = runner.step(wall_depth(2.0), 0.0, target=np.array([5.0, 0.0]), odom=np.zeros(3))
    out = runner.step(wall_depth(4.0), 0.1, odom=np.array([1.0, 0.0, 0.0]))
    assert first.reason == out.reason == "ok" and out.target is None
    np.testing.assert_allclose(out.goal, [2.5, 0.0], atol=1e-6)  # the memory's target (4, 0), placed
    d0, d1 = torch.full((1, 1, 32, 32), 0.2), torch.full((1, 1, 32, 32), 0.4)
    obs = {
        keys.DEPTH: torch.stack([d0, d0, d1], dim=1),  # (1, 3, 1, 32, 32)
        keys.TARGET: torch.tensor([[[5.0, 0.0], [5.0, 0.0], [0.0, 0.0]]]),
        keys.TARGET_SEEN: torch.tensor([[1.0, 1.0, 0.0]]),
        keys.GOAL: torch.tensor([[2.5, 0.0]]),
        keys.GOAL_MASK: torch.zeros(1),
        keys.MEMORY_DEPTH: d0,  # (1, 1, 32, 32)
        keys.MEMORY_TARGET: torch.tensor([[4.0, 0.0]]),
        keys.MEMORY_AGE: torch.tensor([0.1]),
        keys.MEMORY_VALID: torch.ones(1),
    }
    want = policy.predict(obs)
    np.testing.assert_allclose(out.action, want[0].numpy(), atol=1e-5)
    steps = np.diff(np.concatenate([np.zeros((1, 2)), out.full[:, :2]]), axis=0)
    assert np.linalg.norm(steps, axis=-1).max() <= settings.beta + 1e-6  # the same clipping as ViDEN's
    assert out.waypoints.shape == (16, 3) and out.full.shape == (32, 3)


def test_a_baseline_with_a_non_finite_output_stops(settings):
    policy = tiny_baseline("bc_convmlp")
    with torch.no_grad():
        policy.head[-1].bias.fill_(float("nan"))
    out = PolicyRunner.from_policy(policy, settings).step(wall_depth(3.0), 0.0)
    assert out.stop and "non-finite policy output" in out.reason


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_from_checkpoint_drives_a_saved_baseline(name, go2, tmp_path):
    from viden.models.io import save_policy

    config = {"data": {"context": 2, "spacing": 2, "memory_max_age": 5.0}}
    ckpt = save_policy(tmp_path / f"{name}.ckpt", tiny_baseline(name), baseline_cfg(name), config)
    runner = PolicyRunner.from_checkpoint(ckpt, robot=go2, settings={"timeout_ms": 1e6})
    assert runner.observes and runner.backend.name == "eager"
    assert (runner.settings.context, runner.settings.spacing, runner.settings.image_size) == (2, 2, (32, 32))
    outs = drive(runner, n=4)
    assert all(o.reason == "ok" and np.isfinite(o.full).all() for o in outs)


def test_export_refuses_a_baseline_naming_its_class(settings, tmp_path):
    from viden.deploy.export import NotExportableError, export_artifact

    with pytest.raises(NotExportableError, match=r"viden\.models\.baselines\.BCConvMLP.*eager"):
        export_artifact(tiny_baseline("bc_convmlp"), settings, tmp_path / "art")
    assert not (tmp_path / "art").exists()
