# @package _global_
# Fine-tuning on indoor demos (the paper's generalization figure): start from the zero-shot (outdoor)
# model and train on N synthesized indoor demos (20 % task-agnostic, as in the paper). One job per amount:
#   python train.py -m experiment=finetune_indoor finetune.checkpoint=<outdoor run>/checkpoints/last.ckpt \
#       data.synth.n_demos=10,20,30
# then evaluate them together with the zero-shot model (minutes = the duration of each run's demo file):
#   python eval.py suite=generalization checkpoints=[<outdoor ckpt>,<job0 ckpt>,<job1 ckpt>,<job2 ckpt>]
# Network size: experiment=quick's, so the weights of a quick zero-shot checkpoint fit.
defaults:
  - quick
  - _self_

data:
  explore_fraction: 0.2
  synth:
    env: indoor
    n_demos: 20
    seed: 1                 # not the outdoor dataset's seed stream

finetune:
  checkpoint: ???           # the zero-shot checkpoint whose weights are the starting point
  minutes: null             # null: eval measures the duration of data.path's demos

trainer:
  max_epochs: 4
