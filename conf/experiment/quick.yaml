# @package _global_
# The ViDEN that `make demo` trains on 2 CPU cores in 10-20 minutes: python train.py experiment=quick
# 96x96 depth as in the paper (the simulator and the runner need no change), a light CNN, 2 context frames, a
# smaller transformer / U-Net (1.6 M parameters). Its data and training settings are experiment=cpu's: 300
# demonstrations by the realisable operator (half of the walks to the human start where the scene's robot
# starts), turning windows drawn twice as often, batch 64, model=viden_cpu (the paper's ViDEN with kappa = 0,
# p_m = 0.5 and no target dropout). It stops after 1,400 optimizer steps (3.3 epochs), with the learning-rate
# schedule ending there; experiment=cpu trains the same for 7 epochs. docs/findings/quick-1400-steps.md.
defaults:
  - override /trainer: cpu
  - override /model: viden_cpu
  - _self_

data:
  context: 2
  batch_size: 64
  turn_weight: 1.0
  normalizer_windows: 20000
  synth:
    n_demos: 300
    workers: 2
    scene_start_prob: 0.5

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
    warmup_steps: 200
  ema_beta: 0.998
  ema_update_after_step: 200

trainer:
  max_steps: 1400           # caps max_epochs too: trainer.max_steps=-1 trains all 7 epochs (experiment=cpu)
  max_epochs: 7
  limit_val_batches: 0.25
  check_val_every_n_epoch: 2
  log_every_n_steps: 50
