# @package _global_
# The paper's setting (section IV-A): N = 120 demos (about 60 min), kappa = 20 % task-agnostic,
# batch 64, 30 epochs, K = 100 DDPM steps, 5 DDIM steps, EMA 0.999, p_m = 0.7, 50 % target dropout,
# lambda = 2.5 m, h = 32, context 2 (+ the current frame, from the authors' notes). Paper-size networks.
# Table I rows: python train.py -m experiment=paper model=viden,viden_simplified,viden_no_target,bc_convmlp,vint_relative
# (kappa, data.explore_fraction, is 0.2 by default; model=viden_simplified sets it to 0 itself.)
# Several GPUs: add trainer=ddp (data.batch_size is per GPU); on a CPU-only machine add trainer=cpu.
defaults:
  - override /trainer: gpu

data:
  context: 2
  horizon: 32
  goal_lambda: 2.5
  batch_size: 64
  num_workers: 4
  synth:
    n_demos: 120
    explore_fraction: 0.2

trainer:
  max_epochs: 30
