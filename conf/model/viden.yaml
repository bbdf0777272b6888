# ViDEN (paper section II-E/F, Table I). Shapes follow the data; the network size can be scaled for
# a whole experiment through the optional global `size` node (see experiment/quick.yaml, tiny.yaml).
# kappa (the share of task-agnostic demos, 20 % in the paper) is a data setting: data.explore_fraction.
_target_: viden.models.viden.ViDEN
config:
  _target_: viden.models.viden.VidenConfig
  context: ${data.context}
  horizon: ${data.horizon}
  image_size: ${data.image_size}
  token_dim: ${oc.select:size.token_dim,256}
  cnn_channels: ${oc.select:size.cnn_channels,[32,64,128,256]}
  target_dim: ${oc.select:size.target_dim,64}
  n_layers: ${oc.select:size.n_layers,4}
  n_heads: ${oc.select:size.n_heads,4}
  dropout: 0.1
  use_memory: true
  use_target: true
  goal_mask_prob: 0.7       # p_m
  target_dropout: 0.5       # 50 % dropout of the target's positional data
  target_scale: 5.0         # metres
  age_scale: 10.0           # seconds
  train_steps: 100          # K (DDPM)
  infer_steps: 5            # DDIM steps at deployment
  beta_schedule: squaredcos_cap_v2
  clip_sample: true
  unet_channels: ${oc.select:size.unet_channels,[64,128,256]}
  step_embed_dim: ${oc.select:size.step_embed_dim,128}
