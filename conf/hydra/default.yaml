# Run folders: outputs/<task>/<date_time>/ for single runs, outputs/<task>/multirun/<date_time>/<job>/ for -m sweeps.
run:
  dir: ${paths.log_dir}/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${paths.log_dir}/${task_name}/multirun/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}_${hydra.job.override_dirname}
job:
  chdir: false
  config:
    override_dirname:
      exclude_keys: [experiment, hydra.launcher, trainer.max_epochs, paths.log_dir]
