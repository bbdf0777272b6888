# SLURM sweeps, set for Table I: one job per model, each on a GPU of its own (experiment=paper trains with
# trainer=gpu), from docs/training.md#table-i-on-a-slurm-cluster:
#   python train.py -m experiment=paper model=viden,viden_simplified,viden_no_target,bc_convmlp,vint_relative \
#       hydra/launcher=submitit_slurm hydra.launcher.partition=<partition> hydra.sweep.dir=outputs/t1/train resume=true
# One SLURM task per GPU: Lightning's DDP takes its ranks from SLURM, so GPUs and tasks per node follow
# trainer.devices (a number: trainer=ddp trainer.devices=4), nodes trainer.num_nodes; data.batch_size is per GPU.
# A CPU-only job: hydra.launcher.gpus_per_node=0. The plugin's config, spelled out (this file shadows it).
_target_: hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
timeout_min: 240
cpus_per_task: 6             # experiment=paper's 4 loader workers, the training process and one spare
gpus_per_node: ${trainer.devices}
tasks_per_node: ${trainer.devices}
mem_gb: 32                   # per node
nodes: ${trainer.num_nodes}
name: ${hydra.job.name}
stderr_to_stdout: false
partition: null
qos: null
comment: null
constraint: null
exclude: null
gres: null
cpus_per_gpu: null
gpus_per_task: null
mem_per_gpu: null
mem_per_cpu: null
account: null
signal_delay_s: 120          # SLURM signals the job this long before its time limit
max_num_timeout: 3           # ... and submitit submits it again, up to 3 times: with resume=true it continues
additional_parameters: {}    #     from its checkpoints/last.ckpt
array_parallelism: 256
setup: null
