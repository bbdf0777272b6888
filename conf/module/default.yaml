# PolicyModule (viden.training.module): optimiser, schedule and EMA around any policy. train() adds the
# policy and the run config; a partial here because the policy is built from the `model` group.
_target_: viden.training.module.PolicyModule
_partial_: true
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  lr: 1.0e-4
  weight_decay: 1.0e-6
  betas: [0.95, 0.999]
scheduler:
  _target_: viden.training.schedulers.warmup_cosine
  _partial_: true
  warmup_steps: 500          # optimizer steps; total_steps comes from the Trainer
  min_lr_ratio: 0.0
ema_beta: 0.999              # paper: EMA decay rate 0.999
ema_update_after_step: 100
val_num_steps: null          # DDIM steps of validation samples (null = the policy's infer_steps)
n_plot: 4                    # validation trajectories plotted per epoch for image-capable loggers
adopt_normalizer: true
