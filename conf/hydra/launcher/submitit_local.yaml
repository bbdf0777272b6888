# Sweep jobs as local processes through submitit, the same path as submitit_slurm without a cluster (each job a
# submitit job with its own folder under ${hydra.sweep.dir}/.submitit): a check of a SLURM sweep before sending it,
#   python train.py -m hydra/launcher=submitit_local experiment=tiny model=viden,bc_convmlp
# All jobs start at once, one process each (the plugin's config, spelled out: this file shadows it).
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.LocalLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 60
cpus_per_task: 1
gpus_per_node: 0
tasks_per_node: 1
mem_gb: 4
nodes: 1
name: ${hydra.job.name}
stderr_to_stdout: false
