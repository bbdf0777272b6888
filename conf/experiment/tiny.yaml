# @package _global_
# Seconds on a laptop, for tests and smoke runs: python train.py experiment=tiny [model=...] [data.path=...]
# `size` scales every model at once (each conf/model/*.yaml reads the keys it has).
defaults:
  - override /trainer: cpu

data:
  image_size: [32, 32]
  context: 2
  batch_size: 4
  cache: true
  augment: null
  normalizer_windows: 500
  val_fraction: 0.25
  synth:
    n_demos: 8

size:
  token_dim: 32
  cnn_channels: [8, 16, 16, 32]
  target_dim: 16
  n_layers: 1
  n_heads: 2
  unet_channels: [16, 32]
  step_embed_dim: 16
  width_mult: 0.25
  depth_mult: 0.34
  mlp_hidden: [64]
  head_hidden: [64]

module:
  optimizer:
    lr: 1.0e-3
  scheduler:
    warmup_steps: 2
  ema_update_after_step: 0
  n_plot: 2

trainer:
  max_epochs: 2
  limit_train_batches: 3     # 2 epochs x 3 steps, validated after each
  limit_val_batches: 2
  log_every_n_steps: 1
  enable_model_summary: false
  enable_progress_bar: false

callbacks:
  last:
    every_n_train_steps: 1
  progress_bar: null
