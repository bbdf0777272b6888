# Simplified ViDEN (Table I): no memory token, p_m = 0.5, no target dropout. kappa = 0 is a data
# setting: run it with data.explore_fraction=0 (the ablation sweep in experiment/paper.yaml does).
defaults:
  - viden
  - _self_

config:
  use_memory: false
  goal_mask_prob: 0.5
  target_dropout: 0.0
