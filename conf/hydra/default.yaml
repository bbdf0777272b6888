# Run folders: outputs/<task>/<date_time>/ for single runs, outputs/<task>/multirun/<date_time>/<job>/ for -m sweeps.
run:
  dir: ${paths.log_dir}/${task_name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${paths.log_dir}/${task_name}/multirun/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}_${hydra.job.override_dirname}
job:
  # The log file's name (<run>/<name>.log): the task's, whichever entry point runs it (train.py or viden-train).
  name: ${task_name}
  chdir: false
  config:
    override_dirname:
      # Paths stay out of job folder names (a '/' in a name would nest folders).
      exclude_keys: [experiment, hydra.launcher, trainer.max_epochs, paths.log_dir, paths.data_dir, paths.root_dir,
                     data.path, finetune.checkpoint, checkpoint, checkpoints, suite.path, offline.path,
                     artifact, artifact_cache, resume]
# Records what a run folder holds before Hydra writes there (a failed run then removes only what it made) and runs
# the task's own check of the folder first (conf/train.yaml sets one); viden.apps.RunFolderGuard.
callbacks:
  run_folder:
    _target_: viden.apps.RunFolderGuard
    task: ${task_name}
