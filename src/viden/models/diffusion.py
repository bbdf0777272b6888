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


PREDICTION_TYPES = ("epsilon", "sample")
TIMESTEP_SPACINGS = ("leading", "trailing")


def diffusers_schedulers(
    num_train_timesteps: int,
    beta_schedule: str,
    clip_sample: bool,
    clip_sample_range: float = 1.0,
    prediction_type: str = "epsilon",
    timestep_spacing: str = "leading",
) -> tuple[DDPMScheduler, DDIMScheduler]:
    """The diffusers reference schedulers that ``NoiseSchedule`` reproduces."""
    from diffusers import DDIMScheduler, DDPMScheduler  # slow import (~2 s): only when a schedule is built

    kwargs = dict(
        num_train_timesteps=num_train_timesteps,
        beta_schedule=beta_schedule,
        clip_sample=clip_sample,
        clip_sample_range=clip_sample_range,
        prediction_type=prediction_type,
    )
    ddim = DDIMScheduler(**kwargs, set_alpha_to_one=True, steps_offset=0, timestep_spacing=timestep_spacing)
    return DDPMScheduler(**kwargs), ddim


class NoiseSchedule(nn.Module):
    """DDPM forward process and deterministic DDIM (eta = 0) reverse steps over a fixed schedule.

    Args:
        num_train_timesteps: K.
        beta_schedule: a diffusers beta schedule name.
        clip_sample: clip the predicted x_0 to ``[-clip_sample_range, clip_sample_range]``.
        prediction_type: what the network predicts: "epsilon" (the noise, the paper's and NoMaD's choice)
            or "sample" (x_0 itself, whose loss is about the trajectory at every noise level).
        timestep_spacing: DDIM timesteps: "leading" (diffusers' default; with 5 of K = 100 steps it starts
            at t = 80 although sampling starts from pure noise) or "trailing" (starts at t = K - 1).

    Buffers:
        alphas_cumprod: (K,) cumulative product of (1 - beta_k), k = 0..K-1.
    """

    def __init__(
        self,
        num_train_timesteps: int = 100,
        beta_schedule: str = "squaredcos_cap_v2",
        clip_sample: bool = True,
        clip_sample_range: float = 1.0,
        prediction_type: str = "epsilon",
        timestep_spacing: str = "leading",
    ):
        super().__init__()
        if prediction_type not in PREDICTION_TYPES:
            raise ValueError(
                f"NoiseSchedule: prediction_type must be one of {PREDICTION_TYPES}, got {prediction_type!r}"
            )
        if timestep_spacing not in TIMESTEP_SPACINGS:
            raise ValueError(
                f"NoiseSchedule: timestep_spacing must be one of {TIMESTEP_SPACINGS}, got {timestep_spacing!r}"
            )
        ddpm, _ = diffusers_schedulers(num_train_timesteps, beta_schedule, clip_sample, clip_sample_range)
        self.num_train_timesteps = num_train_timesteps
        self.prediction_type, self.timestep_spacing = prediction_type, timestep_spacing
        self.clip_sample = clip_sample
        self.clip_sample_range = clip_sample_range
        self.register_buffer("alphas_cumprod", ddpm.alphas_cumprod.clone().float())

    def add_noise(self, x0: Tensor, noise: Tensor, t: Tensor) -> Tensor:
        """q(x_t | x_0): (B, ...) clean samples, (B, ...) noise, (B,) int timesteps -> (B, ...) noisy."""
        a = self.alphas_cumprod[t].reshape(-1, *([1] * (x0.dim() - 1)))
        return a.sqrt() * x0 + (1.0 - a).sqrt() * noise

    def timesteps(self, num_steps: int) -> list[tuple[int, int]]:
        """DDIM (t, prev_t) pairs, highest t first, spaced as diffusers' ``timestep_spacing`` does.

        E.g. K = 100, 5 steps, "leading" -> (80, 60), (60, 40), (40, 20), (20, 0), (0, -20);
        "trailing" -> (99, 79), (79, 59), (59, 39), (39, 19), (19, -1). prev_t < 0 means "to x_0".
        """
        if not 1 <= num_steps <= self.num_train_timesteps:
            raise ValueError(f"NoiseSchedule: num_steps={num_steps} must be in [1, {self.num_train_timesteps}]")
        if self.timestep_spacing == "trailing":
            ratio = self.num_train_timesteps / num_steps
            ts = [round(self.num_train_timesteps - k * ratio) - 1 for k in range(num_steps)]
            return [(t, t - self.num_train_timesteps // num_steps) for t in ts]
        ratio = self.num_train_timesteps // num_steps
        return [(k * ratio, (k - 1) * ratio) for k in reversed(range(num_steps))]

    def target(self, x0: Tensor, noise: Tensor) -> Tensor:
        """What the network learns to output for a noised ``x0``: the noise or x_0 (``prediction_type``)."""
        return noise if self.prediction_type == "epsilon" else x0

    def ddim_step(self, out: Tensor, t: int, prev_t: int, x: Tensor) -> Tensor:
        """One DDIM update x_t -> x_{prev_t} (eta = 0) from the network's output (noise or x_0, see
        ``prediction_type``); prev_t < 0 means "to x_0"."""
        a_t = self.alphas_cumprod[t]
        a_prev = self.alphas_cumprod[prev_t] if prev_t >= 0 else torch.ones_like(a_t)
        if self.prediction_type == "epsilon":
            eps = out
            x0 = (x - (1.0 - a_t).sqrt() * eps) / a_t.sqrt()
        else:
            x0 = out
            eps = (x - a_t.sqrt() * x0) / (1.0 - a_t).sqrt()
        if self.clip_sample:
            x0 = x0.clamp(-self.clip_sample_range, self.clip_sample_range)
        return a_prev.sqrt() * x0 + (1.0 - a_prev).sqrt() * eps
