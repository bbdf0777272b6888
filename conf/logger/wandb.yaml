# Offline by default: no account, no network. `wandb sync <run>/wandb/offline-*` uploads later.
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  project: viden
  name: ${task_name}
  save_dir: ${paths.output_dir}
  offline: true
  log_model: false
