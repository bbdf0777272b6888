# ViNT with the goal image replaced by the relative target position (Table I): EfficientNet per frame,
# goal token from the intermediate goal (masked when unavailable), transformer, regression head.
_target_: viden.models.baselines.ViNTRelative
config:
  _target_: viden.models.baselines.ViNTRelativeConfig
  context: ${data.context}
  horizon: ${data.horizon}
  image_size: ${data.image_size}
  width_mult: ${size.width_mult}
  depth_mult: ${size.depth_mult}
  pretrained_path: null
  token_dim: ${size.token_dim}
  n_layers: ${size.n_layers}
  n_heads: ${size.n_heads}
  dropout: 0.1
  hidden: ${size.head_hidden}
  goal_mask_prob: 0.0       # ViNT trains with the goal; it is still hidden where a demo has none
  target_scale: 5.0
