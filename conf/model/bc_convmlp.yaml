# BC-ConvMLP (Table I): EfficientNet over the stacked depth context + target MLP -> MLP regressing the
# trajectory; no goal input. `size.width_mult` / `size.depth_mult` scale the EfficientNet (1.0 = B0).
_target_: viden.models.baselines.BCConvMLP
config:
  _target_: viden.models.baselines.BCConvMLPConfig
  context: ${data.context}
  horizon: ${data.horizon}
  image_size: ${data.image_size}
  width_mult: ${oc.select:size.width_mult,1.0}
  depth_mult: ${oc.select:size.depth_mult,1.0}
  pretrained_path: null     # a local EfficientNet state dict; nothing is downloaded
  target_dim: ${oc.select:size.target_dim,64}
  hidden: ${oc.select:size.mlp_hidden,[512,256]}
  dropout: 0.1
  target_scale: 5.0
