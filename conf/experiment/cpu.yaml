# @package _global_
# The ViDEN that learns to go around what its camera sees on a 2-core CPU within an hour (synthesis included):
# python train.py experiment=cpu
# experiment=quick's network, 300 demonstrations by the realisable operator (half of the walks to the human
# start where the scene's robot starts), turning windows drawn twice as often, batch 64, 7 epochs.
# The model is model=viden_cpu: the ViDEN with three of the simplified ViDEN's training settings (kappa = 0,
# p_m = 0.5, no target dropout), which at this budget go round moderate's obstacles where the paper's settings
# collide; `experiment=cpu model=viden` trains the ViDEN with the paper's settings (docs/training.md).
defaults:
  - quick
  - override /model: viden_cpu
  - _self_

data:
  batch_size: 64
  turn_weight: 1.0
  synth:
    n_demos: 300
    workers: 2
    scene_start_prob: 0.5
  normalizer_windows: 20000

module:
  ema_beta: 0.998
  ema_update_after_step: 200
  scheduler:
    warmup_steps: 200

trainer:
  max_epochs: 7
  limit_val_batches: 0.25
  check_val_every_n_epoch: 2
  log_every_n_steps: 50
