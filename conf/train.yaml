# python train.py [model=...] [data=...] [trainer=...] [experiment=quick|paper|tiny] [logger=csv|wandb|none]
defaults:
  - _self_
  - paths: default
  - data: sim
  - model: viden
  - trainer: cpu
  - callbacks: default
  - logger: csv
  - module: default
  - hydra: default
  - experiment: null

task_name: train
seed: 0
# Resume: ckpt_path=<run>/checkpoints/last.ckpt continues where that run stopped.
ckpt_path: null
