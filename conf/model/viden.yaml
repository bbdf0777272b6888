# ViDEN (paper section II-E/F, Table I). Shapes follow the data; the network size can be scaled for
# a whole experiment through the optional global `size` node (see experiment/quick.yaml, tiny.yaml).
# kappa (the share of task-agnostic demos, 20 % in the paper) is a data setting: data.explore_fraction.
_target_: viden.models.viden.ViDEN
config:
  _target_: viden.models.viden.VidenConfig
  context: ${data.context}
  horizon: ${data.horizon}
  image_size: ${data.image_size}
  token_dim: ${size.token_dim}
  cnn_channels: ${size.cnn_channels}
  target_dim: ${size.target_dim}
  n_layers: ${size.n_layers}
  n_heads: ${size.n_heads}
  dropout: 0.1
  use_memory: true
  use_target: true
  goal_mask_prob: 0.7       # p_m
  target_dropout: 0.5       # 50 % dropout of the target's positional data
  dropout_memory: false     # true: the dropout hides the memory token (a past detection) too
  target_scale: 5.0         # metres
  age_scale: 10.0           # seconds
  train_steps: 100          # K (DDPM)
  infer_steps: 5            # DDIM steps at deployment
  beta_schedule: squaredcos_cap_v2
  clip_sample: true
  prediction_type: ${diffusion.prediction_type}
  timestep_spacing: ${diffusion.timestep_spacing}
  unet_channels: ${size.unet_channels}
  unet_kernel: ${size.unet_kernel}
  step_embed_dim: ${size.step_embed_dim}
