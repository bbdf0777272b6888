# @package _global_
# ViDEN as experiment=cpu trains it: the paper's network and inputs, memory token included, with three training
# settings of the simplified ViDEN: kappa = 0 (the task-agnostic demos left out of training), goal masking
# p_m = 0.5, no target dropout. At experiment=cpu's budget they went round more of Table I's moderate obstacles
# than the paper's ViDEN settings (model=viden): docs/findings/viden-cpu-model.md. Global like viden_simplified,
# so that its one data setting (kappa) travels with the model choice.
defaults:
  - /model/viden@model
  - _self_

model:
  config:
    goal_mask_prob: 0.5
    target_dropout: 0.0

data:
  explore_fraction: 0.0
