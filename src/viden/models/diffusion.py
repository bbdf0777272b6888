"""The diffusion schedule in pure torch: DDPM noising for training and a fixed-step DDIM sampler.

The cumulative alphas come from diffusers' ``DDPMScheduler`` (the reference, so every diffusers beta
schedule is available), are kept as a registered buffer and used by tensor maths only, so that the
sampling loop traces into TorchScript / ONNX without diffusers. ``tests/models/test_diffusion.py``
checks ``add_noise`` and the DDIM loop against diffusers' ``DDPMScheduler.add_noise`` and
``DDIMScheduler.step`` (eta = 0, "leading" timestep spacing, ``set_alpha_to_one=True``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import Tensor, nn

if TYPE_CHECKING:
    from diffusers import DDIMScheduler, DDPMScheduler


def diffusers_schedulers(
    num_train_timesteps: int, beta_schedule: str, clip_sample: bool, clip_sample_range: float = 1.0
) -> tuple[DDPMScheduler, DDIMScheduler]:
    """The diffusers reference schedulers (epsilon prediction) that ``NoiseSchedule`` reproduces."""
    from diffusers import DDIMScheduler, DDPMScheduler  # slow import (~2 s): only when a schedule is built

    kwargs = dict(
        num_train_timesteps=num_train_timesteps,
        beta_schedule=beta_schedule,
        clip_sample=clip_sample,
        clip_sample_range=clip_sample_range,
        prediction_type="epsilon",
    )
    return DDPMScheduler(**kwargs), DDIMScheduler(**kwargs, set_alpha_to_one=True, steps_offset=0)


class NoiseSchedule(nn.Module):
    """DDPM forward process and deterministic DDIM (eta = 0) reverse steps over a fixed schedule.

    Buffers:
        alphas_cumprod: (K,) cumulative product of (1 - beta_k), k = 0..K-1.
    """

    def __init__(
        self,
        num_train_timesteps: int = 100,
        beta_schedule: str = "squaredcos_cap_v2",
        clip_sample: bool = True,
        clip_sample_range: float = 1.0,
    ):
        super().__init__()
        ddpm, _ = diffusers_schedulers(num_train_timesteps, beta_schedule, clip_sample, clip_sample_range)
        self.num_train_timesteps = num_train_timesteps
        self.clip_sample = clip_sample
        self.clip_sample_range = clip_sample_range
        self.register_buffer("alphas_cumprod", ddpm.alphas_cumprod.clone().float())

    def add_noise(self, x0: Tensor, noise: Tensor, t: Tensor) -> Tensor:
        """q(x_t | x_0): (B, ...) clean samples, (B, ...) noise, (B,) int timesteps -> (B, ...) noisy."""
        a = self.alphas_cumprod[t].reshape(-1, *([1] * (x0.dim() - 1)))
        return a.sqrt() * x0 + (1.0 - a).sqrt() * noise

    def timesteps(self, num_steps: int) -> list[tuple[int, int]]:
        """DDIM (t, prev_t) pairs, highest t first, with diffusers' "leading" spacing.

        E.g. K = 100, 5 steps -> (80, 60), (60, 40), (40, 20), (20, 0), (0, -20); prev_t < 0 means "to x_0".
        """
        if not 1 <= num_steps <= self.num_train_timesteps:
            raise ValueError(f"NoiseSchedule: num_steps={num_steps} must be in [1, {self.num_train_timesteps}]")
        ratio = self.num_train_timesteps // num_steps
        return [(k * ratio, (k - 1) * ratio) for k in reversed(range(num_steps))]

    def ddim_step(self, eps: Tensor, t: int, prev_t: int, x: Tensor) -> Tensor:
        """One DDIM update x_t -> x_{prev_t} from the predicted noise (eta = 0); prev_t < 0 means "to x_0"."""
        a_t = self.alphas_cumprod[t]
        a_prev = self.alphas_cumprod[prev_t] if prev_t >= 0 else torch.ones_like(a_t)
        x0 = (x - (1.0 - a_t).sqrt() * eps) / a_t.sqrt()
        if self.clip_sample:
            x0 = x0.clamp(-self.clip_sample_range, self.clip_sample_range)
        return a_prev.sqrt() * x0 + (1.0 - a_prev).sqrt() * eps
