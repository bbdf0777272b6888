# @package _global_
# Fine-tuning on synthesized indoor demos (the paper's generalization figure): experiment=finetune's settings on
# N indoor demos (20 % task-agnostic, as in the paper). One job per amount:
#   python train.py -m experiment=finetune_indoor checkpoint=<outdoor run>/checkpoints/last.ckpt \
#       data.synth.n_demos=10,20,30
# then evaluate them together with the zero-shot model (minutes = the duration of each run's demo file):
#   python eval.py suite=generalization checkpoints=[<outdoor ckpt>,<job0 ckpt>,<job1 ckpt>,<job2 ckpt>]
# The settings are the ones docs/findings/finetune-indoor.md was measured with: batch 32, every window drawn
# alike, the whole schedule over the 4 epochs.
defaults:
  - finetune
  - _self_

data:
  synth:
    env: indoor
