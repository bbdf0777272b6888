# @package _global_
# The ViDEN that learns to go around what its camera sees on a 2-core CPU within an hour (synthesis included):
# python train.py experiment=cpu
# experiment=quick (its network, 300 demonstrations, batch 64, model=viden_cpu) trained to the end of its 7
# epochs instead of stopping at 1,400 steps. `experiment=cpu model=viden` trains the ViDEN with the paper's
# settings (kappa = 0.2, p_m = 0.7, target dropout 0.5; docs/findings/viden-cpu-model.md).
defaults:
  - quick
  - _self_

trainer:
  max_steps: -1
