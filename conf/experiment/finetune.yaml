# @package _global_
# Fine-tune a trained checkpoint on new demos (viden.training.finetune):
#   python train.py experiment=finetune checkpoint=<run>/checkpoints/last.ckpt data.path=<new demos.h5>
# or on synthesized ones: data.synth.env=indoor data.synth.n_demos=20 (instead of data.path).
# checkpoint= names the start (here it does not resume; a killed fine-tune continues with resume=true). The model,
# its normaliser and the window settings are the checkpoint's, whatever model= says; new demos of another frame
# rate or camera than the checkpoint's are refused before training. finetune.replay draws that share of the
# training windows from the demo files the checkpoint was trained on (its data.path, which must be where it was).
defaults:
  - quick
  - _self_

data:
  explore_fraction: 0.2
  batch_size: 32
  turn_weight: 0.0
  normalizer_windows: 5000
  synth:
    env: indoor
    n_demos: 20
    seed: 1                 # not the outdoor dataset's seed stream
    workers: 1
    scene_start_prob: 0.0

finetune:
  checkpoint: null          # the start; checkpoint= sets it too
  minutes: null             # null: eval measures the duration of data.path's demos
  replay: 0.0               # share of the training windows drawn from the checkpoint's own demo files
  refit_normalizer: false   # true: fit the action normaliser again on the new demos (false: keep the start's)

module:
  scheduler:
    warmup_steps: 100
  ema_beta: 0.995
  ema_update_after_step: 50

trainer:
  max_steps: -1
  max_epochs: 4
  log_every_n_steps: 20
  check_val_every_n_epoch: 1
  limit_val_batches: 1.0
