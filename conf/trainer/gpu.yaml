# One GPU, bf16 autocast (the U-Net and transformer are fine in bf16; weights and EMA stay fp32).
defaults:
  - default
  - _self_

accelerator: gpu
devices: 1
precision: bf16-mixed
