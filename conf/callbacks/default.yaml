# name -> callback; train() instantiates every value (set one to null to drop it).
best:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: best_epoch{epoch:03d}
  auto_insert_metric_name: false
  monitor: val/ade
  mode: min
  save_top_k: 1
  save_last: false
last:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  save_top_k: 0
  save_last: true            # checkpoints/last.ckpt: resume with checkpoint=<run>/checkpoints/last.ckpt
  every_n_train_steps: 200   # also mid-epoch, so that a killed run loses little
  enable_version_counter: false  # a resumed run writes last.ckpt again, never a last-v1.ckpt beside it
at_end:
  _target_: viden.training.callbacks.CheckpointAtEnd
  dirpath: ${paths.output_dir}/checkpoints
  filename: last             # the run's final weights, whatever its step count (last saves every 200 steps)
on_interrupt:
  _target_: viden.training.callbacks.CheckpointOnInterrupt
  dirpath: ${paths.output_dir}/checkpoints
  filename: last             # a crash or Ctrl-C leaves last.ckpt exactly where it stopped
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
