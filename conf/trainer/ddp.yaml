# Several GPUs and/or nodes with Lightning's DDP: trainer.devices=4 trainer.num_nodes=2 (under SLURM
# use hydra/launcher=submitit_slurm with tasks_per_node = devices). data.batch_size is per GPU.
defaults:
  - default
  - _self_

accelerator: gpu
devices: auto
precision: bf16-mixed
sync_batchnorm: true        # the EfficientNet baselines use BatchNorm
use_distributed_sampler: true
strategy:
  _target_: lightning.pytorch.strategies.DDPStrategy
  find_unused_parameters: false
