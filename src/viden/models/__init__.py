"""Policies as plain ``nn.Module``s (no Lightning): ViDEN and its variants, the BC-ConvMLP and ViNT baselines.

Modules: ``viden`` (ViDEN + VidenConfig), ``baselines`` (BCConvMLP, ViNTRelative), ``encoders``,
``unet1d``, ``diffusion`` (pure-torch DDPM / DDIM), ``efficientnet``, ``io`` (checkpoint loading),
``synthetic`` (random batches for tests and benchmarks). Hydra builds them from ``conf/model/*.yaml``.
"""
