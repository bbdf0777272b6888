# BC-ConvMLP (Table I): EfficientNet over the stacked depth context + target MLP -> MLP regressing the
# trajectory; no goal input. `size.width_mult` / `size.depth_mult` scale the EfficientNet (1.0 = B0).
_target_: viden.models.baselines.BCConvMLP
config:
  _target_: viden.models.baselines.BCConvMLPConfig
  context: ${data.context}
  horizon: ${data.horizon}
  image_size: ${data.image_size}
  width_mult: ${size.width_mult}
  depth_mult: ${size.depth_mult}
  pretrained_path: null     # a local EfficientNet state dict; nothing is downloaded
  target_dim: ${size.target_dim}
  hidden: ${size.mlp_hidden}
  dropout: 0.1
  target_scale: 5.0
