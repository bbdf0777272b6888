# @package _global_
# Fine-tuning on indoor demos (the paper's generalization figure): start from the zero-shot (outdoor)
# model and train on N synthesized indoor demos (20 % task-agnostic, as in the paper). One job per amount:
#   python train.py -m experiment=finetune_indoor finetune.checkpoint=<outdoor run>/checkpoints/last.ckpt \
#       data.synth.n_demos=10,20,30
# then evaluate them together with the zero-shot model (minutes = the duration of each run's demo file):
#   python eval.py suite=generalization checkpoints=[<outdoor ckpt>,<job0 ckpt>,<job1 ckpt>,<job2 ckpt>]
# Network size: experiment=quick's, so the weights of a quick (or cpu) zero-shot checkpoint fit. The training
# settings are the ones docs/findings/finetune-indoor.md was measured with: the paper's ViDEN
# settings (model=viden), batch 32, every window drawn alike, the whole schedule over the 4 epochs.
defaults:
  - quick
  - override /model: viden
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
  checkpoint: ???           # the zero-shot checkpoint whose weights are the starting point
  minutes: null             # null: eval measures the duration of data.path's demos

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
