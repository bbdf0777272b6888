# @package _global_
# A ViDEN that trains on 2 CPU cores in about 10 minutes: python train.py experiment=quick
# 96x96 depth as in the paper (the simulator and the runner need no change), a light CNN, 2 context
# frames, a smaller transformer / U-Net, fewer demos; EMA decay shortened to fit the short run.
defaults:
  - override /trainer: cpu

data:
  context: 2
  batch_size: 32
  normalizer_windows: 5000
  synth:
    n_demos: 60

size:
  token_dim: 128
  cnn_channels: [16, 32, 64, 64]
  target_dim: 32
  n_layers: 2
  n_heads: 4
  unet_channels: [32, 64, 128]
  step_embed_dim: 64
  width_mult: 0.5
  depth_mult: 0.5
  mlp_hidden: [256, 128]
  head_hidden: [256, 128]

diffusion:
  prediction_type: sample   # x_0 prediction: the goal conditioning is learned in minutes, not hours
  timestep_spacing: trailing

module:
  optimizer:
    lr: 1.0e-3
  scheduler:
    warmup_steps: 100
  ema_beta: 0.995
  ema_update_after_step: 50

trainer:
  max_epochs: 8
  log_every_n_steps: 20
