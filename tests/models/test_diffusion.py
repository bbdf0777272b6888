"""The pure-torch DDPM / DDIM schedule reproduces diffusers."""

from __future__ import annotations

import pytest
import torch

from viden.models.diffusion import NoiseSchedule, diffusers_schedulers


@pytest.mark.parametrize("schedule", ["squaredcos_cap_v2", "linear"])
def test_add_noise_matches_diffusers(schedule):
    ours = NoiseSchedule(100, schedule, clip_sample=True)
    ddpm, _ = diffusers_schedulers(100, schedule, clip_sample=True)
    g = torch.Generator().manual_seed(0)
    x0, noise = torch.randn(8, 32, 4, generator=g), torch.randn(8, 32, 4, generator=g)
    t = torch.randint(0, 100, (8,), generator=g)
    torch.testing.assert_close(ours.add_noise(x0, noise, t), ddpm.add_noise(x0, noise, t), atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("spacing", ["leading", "trailing"])
@pytest.mark.parametrize("prediction", ["epsilon", "sample"])
@pytest.mark.parametrize(("num_steps", "clip"), [(5, True), (10, False), (1, True), (7, True)])
def test_ddim_loop_matches_diffusers(num_steps, clip, prediction, spacing):
    ours = NoiseSchedule(100, "squaredcos_cap_v2", clip, 1.0, prediction, spacing)
    _, ddim = diffusers_schedulers(100, "squaredcos_cap_v2", clip, 1.0, prediction, spacing)
    ddim.set_timesteps(num_steps)
    assert [t for t, _ in ours.timesteps(num_steps)] == ddim.timesteps.tolist()

    w = torch.randn(4, 4, generator=torch.Generator().manual_seed(1))

    def eps_model(x, t):  # any deterministic function of (x, t) will do
        return torch.tanh(x @ w) * (1.0 + t / 100.0)

    x_ref = x_ours = torch.randn(3, 32, 4, generator=torch.Generator().manual_seed(2)) * 1.5
    for t in ddim.timesteps:
        x_ref = ddim.step(eps_model(x_ref, int(t)), t, x_ref, eta=0.0).prev_sample
    for t, prev in ours.timesteps(num_steps):
        x_ours = ours.ddim_step(eps_model(x_ours, t), t, prev, x_ours)
    torch.testing.assert_close(x_ours, x_ref, atol=1e-5, rtol=1e-5)


def test_schedule_is_a_buffer_and_validates():
    s = NoiseSchedule()
    assert "alphas_cumprod" in dict(s.named_buffers())
    assert s.timesteps(5) == [(80, 60), (60, 40), (40, 20), (20, 0), (0, -20)]
    trailing = NoiseSchedule(timestep_spacing="trailing")
    assert trailing.timesteps(5) == [(99, 79), (79, 59), (59, 39), (39, 19), (19, -1)]
    assert torch.equal(NoiseSchedule(prediction_type="sample").target(torch.ones(2), torch.zeros(2)), torch.ones(2))
    with pytest.raises(ValueError, match="prediction_type"):
        NoiseSchedule(prediction_type="v_prediction")
    with pytest.raises(ValueError, match="num_steps"):
        s.timesteps(0)
