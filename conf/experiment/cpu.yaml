# @package _global_
# The ViDEN that learns to go around what its camera sees on a 2-core CPU within an hour (synthesis included):
# python train.py experiment=cpu
# experiment=quick trained to the end of 7 epochs instead of stopping early: the same network, 300
# demonstrations by the realisable operator (half of the walks to the human start where the scene's robot
# starts), turning windows drawn twice as often, batch 64. The model is model=viden_cpu: the ViDEN with three of
# the simplified ViDEN's training settings (kappa = 0, p_m = 0.5, no target dropout), which at this budget go
# round moderate's obstacles where the paper's settings collide; `experiment=cpu model=viden` trains the ViDEN
# with the paper's settings (docs/training.md).
defaults:
  - quick
  - _self_

trainer:
  max_steps: -1
