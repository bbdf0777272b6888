# @package _global_
# Simplified ViDEN (Table I): kappa = 0 (no task-agnostic demos), no memory token, p_m = 0.5, no target
# dropout. It is global so that its one data setting (kappa) travels with the model choice.
defaults:
  - /model/viden@model
  - _self_

model:
  config:
    use_memory: false
    goal_mask_prob: 0.5
    target_dropout: 0.0

data:
  explore_fraction: 0.0
