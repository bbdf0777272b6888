# python train.py [model=...] [data=...] [trainer=...] [experiment=quick|paper|tiny] [logger=csv|wandb|none]
defaults:
  - _self_
  - paths: default
  - data: sim
  - detector: sim
  - model: viden
  - trainer: cpu
  - callbacks: default
  - logger: csv
  - module: default
  - hydra: default
  - experiment: null

task_name: train
# The model= choice, stored in every checkpoint's config so eval tables can name their rows.
model_name: ${hydra:runtime.choices.model}
seed: 0
# Resume: checkpoint=<run>/checkpoints/last.ckpt continues where that run stopped (under experiment=finetune it
# names the checkpoint a new run starts from).
checkpoint: null
# resume=true: a run whose folder holds this configuration's finished run does nothing; a killed one continues
# from its checkpoints/last.ckpt. With a fixed sweep folder a killed sweep started again skips what is done:
# python train.py -m model=viden,bc_convmlp hydra.sweep.dir=outputs/sweeps/t1 resume=true
resume: false
# A second training in the folder of another run is refused before Hydra rewrites that run's .hydra/ files.
hydra:
  callbacks:
    run_folder:
      check: {_target_: viden.training.train.check_run_folder, _partial_: true}

# Network size knobs read by conf/model/*.yaml (each model reads the ones it has); paper size here,
# experiments (quick, tiny) scale every model at once.
size:
  token_dim: 256
  cnn_channels: [32, 64, 128, 256]
  target_dim: 64
  n_layers: 4
  n_heads: 4
  unet_channels: [64, 128, 256]
  unet_kernel: 3         # NoMaD's U-Net (diffusion_policy's default kernel): 40 % fewer MACs than 5
  step_embed_dim: 128
  width_mult: 1.0        # EfficientNet multipliers of the baselines (1.0 = B0)
  depth_mult: 1.0
  mlp_hidden: [512, 256] # BC-ConvMLP's regression MLP
  head_hidden: [256, 128] # ViNT-relative's regression head

# What ViDEN's denoiser predicts and how DDIM spaces its steps (conf/model/viden.yaml reads these).
# The paper's setting is epsilon prediction; experiment=quick uses "sample" (x_0) prediction, which
# learns the goal conditioning within a CPU budget (docs/findings/x0-prediction.md).
diffusion:
  prediction_type: epsilon
  # diffusers' default "leading" spacing starts 5 DDIM steps at t = 80; "trailing" starts at t = 99 (pure
  # noise), which suits x_0 prediction; with epsilon prediction t = 99 divides by sqrt(alpha_bar) ~ 5e-4.
  timestep_spacing: leading
