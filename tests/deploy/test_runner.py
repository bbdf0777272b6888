"""PolicyRunner with the eager backend: caching, determinism, stops, limits, settings from a checkpoint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.deploy.conftest import tiny_policy, wall_depth
from viden.deploy.runner import PolicyRunner
from viden.deploy.settings import RunnerSettings, check_stream_rate, settings_from_config


@pytest.fixture(scope="module")
def settings(go2):
    return settings_from_config({}, tiny_policy().config, go2, max_frame_age=0.3, timeout_ms=1e6)


def drive(runner: PolicyRunner, n: int = 8, seed: int = 0, jitter: bool = True):
    """Steps the runner over ``n`` frames (irregular stamps, a dropped frame, target seen 2 of 3 frames)."""
    rng = np.random.default_rng(seed)
    t, outs = 0.0, []
    for i in range(n):
        t += 0.1 + (rng.uniform(-0.03, 0.03) if jitter else 0.0) + (0.1 if i == 4 else 0.0)
        depth = rng.uniform(0.3, 12.0, (48, 64)).astype(np.float32)  # another resolution, beyond max_depth too
        depth[:3] = 0.0
        target = np.array([4.0, 1.0 - 0.1 * i]) if i % 3 else None
        outs.append(runner.step(depth, t, target=target, odom=np.array([0.08 * i, 0.0, 0.02 * i])))
    return outs


def test_cached_features_equal_recomputing_every_context_frame(settings):
    policy = tiny_policy()
    cached = drive(PolicyRunner.from_policy(policy, settings, seed=1))
    naive = drive(PolicyRunner.from_policy(policy, settings, seed=1, cache_features=False))
    for a, b in zip(cached, naive):
        assert a.reason == b.reason == "ok"
        np.testing.assert_allclose(a.action, b.action, atol=1e-5)


def test_outputs_match_a_direct_predict_call(settings):
    """One step equals ``ViDEN.predict`` on the observation the runner builds (same noise)."""
    from viden import keys

    policy = tiny_policy()
    runner = PolicyRunner.from_policy(policy, settings)
    noise = np.random.default_rng(0).standard_normal((32, 4)).astype(np.float32)
    out = runner.step(wall_depth(2.0), 0.0, target=np.array([5.0, 0.0]), noise=noise)
    x = torch.full((1, 3, 1, 32, 32), 0.2)
    obs = {
        keys.DEPTH: x,
        keys.TARGET: torch.tensor([[[5.0, 0.0]] * 3]),
        keys.TARGET_SEEN: torch.ones(1, 3),
        keys.GOAL: torch.tensor([[2.5, 0.0]]),
        keys.GOAL_MASK: torch.zeros(1),
        keys.MEMORY_DEPTH: x[:, 0],
        keys.MEMORY_TARGET: torch.tensor([[5.0, 0.0]]),
        keys.MEMORY_AGE: torch.zeros(1),
        keys.MEMORY_VALID: torch.ones(1),
    }
    want = policy.predict(obs, num_steps=5, noise=torch.from_numpy(noise)[None])[0].numpy()
    np.testing.assert_allclose(out.action, want, atol=1e-5)
    np.testing.assert_allclose(out.goal, [2.5, 0.0])
    assert out.waypoints.shape == (16, 3) and out.full.shape == (32, 3)


def test_deterministic_given_a_seed(settings):
    policy = tiny_policy()
    a = drive(PolicyRunner.from_policy(policy, settings, seed=5))
    runner = PolicyRunner.from_policy(policy, settings, seed=5)
    drive(runner, n=3)
    runner.reset()
    b = drive(runner)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.full, y.full)


def test_stale_frame_nan_depth_and_old_stamps_stop(settings):
    runner = PolicyRunner.from_policy(tiny_policy(), settings)
    out = runner.step(wall_depth(3.0), 1.0, now=1.5)
    assert out.stop and "stale" in out.reason
    assert not out.waypoints.any() and out.waypoints.shape == (16, 3)
    assert not runner.step(wall_depth(3.0), 1.0, now=1.05).stop
    bad = wall_depth(3.0)
    bad[5, 5] = np.nan
    out = runner.step(bad, 1.1)
    assert out.stop and "non-finite depth" in out.reason
    out = runner.step(wall_depth(3.0), 1.0)
    assert out.stop and "not after" in out.reason
    assert runner.step(wall_depth(3.0), 1.2, target=np.array([np.nan, 1.0])).stop
    clock_runner = PolicyRunner.from_policy(tiny_policy(), settings, clock=lambda: 10.0)
    assert clock_runner.step(wall_depth(3.0), 9.0).stop


def test_a_run_of_stops_warns_once(settings, caplog):
    """Every stopped frame is returned as a stop, but a run of stops for one reason logs one warning."""
    runner = PolicyRunner.from_policy(tiny_policy(), settings)
    bad = wall_depth(3.0)
    bad[5, 5] = np.nan
    with caplog.at_level("DEBUG", logger="viden.deploy.runner"):
        assert all(runner.step(bad, 0.1 * i).stop for i in range(4))
        assert not runner.step(wall_depth(3.0), 0.5).stop
        assert runner.step(bad, 0.6).stop
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 2 and all("non-finite depth" in w for w in warnings)
    assert sum("non-finite depth" in r.getMessage() for r in caplog.records if r.levelname == "DEBUG") == 3
    assert any("resumes" in r.getMessage() for r in caplog.records if r.levelname == "INFO")


def test_non_finite_network_output_stops(settings):
    policy = tiny_policy()
    with torch.no_grad():
        policy.unet.out.bias.fill_(float("nan"))
    out = PolicyRunner.from_policy(policy, settings).step(wall_depth(3.0), 0.0)
    assert out.stop and "non-finite policy output" in out.reason


def test_timeout_stops(settings):
    from dataclasses import replace

    runner = PolicyRunner.from_policy(tiny_policy(), replace(settings, timeout_ms=1e-3))
    out = runner.step(wall_depth(3.0), 0.0)
    assert out.stop and "timeout" in out.reason


def test_steps_never_exceed_the_robots_beta(settings):
    """A normaliser fitted on fast demos (0.6 m / frame) still gives at most beta = 0.1 m per step."""
    from viden.data.normalize import Normalizer

    policy = tiny_policy()
    policy.set_normalizer(Normalizer(torch.tensor([-0.6, -0.6]), torch.tensor([0.6, 0.6]), 0.3))
    for out in drive(PolicyRunner.from_policy(policy, settings), n=6):
        steps = np.diff(np.concatenate([np.zeros((1, 2)), out.full[:, :2]]), axis=0)
        assert np.linalg.norm(steps, axis=-1).max() <= settings.beta + 1e-6


def test_box_is_located_in_the_depth(settings):
    """A 'person' 3 m ahead in front of a 9 m wall: the box gives the target (3, 0) and the goal (2.5, 0)."""
    depth = np.full((64, 64), 9.0, np.float32)
    depth[16:48, 28:36] = 3.0
    runner = PolicyRunner.from_policy(tiny_policy(), settings)
    out = runner.step(depth, 0.0, box=np.array([27.0, 16.0, 37.0, 48.0]))
    np.testing.assert_allclose(out.target, [3.0, 0.0], atol=0.05)
    np.testing.assert_allclose(out.goal, [2.5, 0.0], atol=0.05)
    assert runner.step(depth, 0.1, box=np.array([0.0, 0.0, 0.5, 0.5])).goal_mask == 0.0  # memory goal


def test_from_checkpoint_reads_the_training_settings(tiny_ckpt, go2):
    runner = PolicyRunner.from_checkpoint(tiny_ckpt, robot=go2)
    s = runner.settings
    assert (s.context, s.spacing, s.memory_max_age, s.image_size) == (2, 2, 5.0, (32, 32))
    assert s.beta == pytest.approx(0.1) and s.num_steps == 5 and s.execute == 16
    assert s.context_offsets() == pytest.approx([0.4, 0.2, 0.0])


def test_settings_follow_the_run_config(go2):
    cfg = tiny_policy().config
    s = settings_from_config({"data": {"memory_max_age": None, "spacing": 3, "goal_lambda": 1.5}}, cfg, go2)
    assert (s.memory_max_age, s.spacing, s.goal_lambda) == (None, 3, 1.5)
    with pytest.raises(ValueError, match=r"data\.context=4"):
        settings_from_config({"data": {"context": 4}}, cfg, go2)


def test_the_settings_take_the_recorded_rate_and_refuse_a_slower_stream(go2):
    policy = tiny_policy()
    recorded = {"data": {"rate_hz": 10.0}, "trained_on": {"rate_hz": 20.0}}  # what training recorded wins
    s = settings_from_config(recorded, policy.config, go2)
    assert s.rate_hz == 20.0 and s.beta == pytest.approx(1.0 / 20.0) and s.frame_dt == 0.05
    assert settings_from_config({"data": {"rate_hz": 15.0}}, policy.config, go2).rate_hz == 15.0  # older checkpoints
    assert settings_from_config({}, policy.config, go2).rate_hz == 10.0
    with pytest.raises(ValueError, match=r"the stream gives 10 Hz frames, but the policy was trained on 20 Hz"):
        settings_from_config(recorded, policy.config, go2, stream_rate_hz=10.0)
    assert settings_from_config(recorded, policy.config, go2, stream_rate_hz=30.0).stream_rate_hz == 30.0  # faster
    check_stream_rate(20.0, 19.2)  # within 5 %: a measured rate jitters
    check_stream_rate(20.0, None)  # unknown: not checked
    with pytest.raises(ValueError, match="expected a positive frame rate"):
        RunnerSettings(stream_rate_hz=0.0)
