# ViDEN without target labels (Table I): no target input, no goal (it is placed from the target, so the
# goal token is always masked) and no memory (a past detection). goal_mask_prob / target_dropout then
# have nothing to act on. See viden.models.viden for this reading of the ablation.
defaults:
  - viden
  - _self_

config:
  use_target: false
  use_memory: false
