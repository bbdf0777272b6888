# ViNT with the goal image replaced by the relative target position (Table I): EfficientNet per frame,
# goal token from the intermediate goal (masked when unavailable), transformer, regression head.
_target_: viden.models.baselines.ViNTRelative
config:
  _target_: viden.models.baselines.ViNTRelativeConfig
  context: ${data.context}
  horizon: ${data.horizon}
  image_size: ${data.image_size}
  width_mult: ${oc.select:size.width_mult,1.0}
  depth_mult: ${oc.select:size.depth_mult,1.0}
  pretrained_path: null
  token_dim: ${oc.select:size.token_dim,256}
  n_layers: ${oc.select:size.n_layers,4}
  n_heads: ${oc.select:size.n_heads,4}
  dropout: 0.1
  hidden: ${oc.select:size.mlp_hidden,[256,128]}
  goal_mask_prob: 0.0       # ViNT trains with the goal; it is still hidden where a demo has none
  target_scale: 5.0
