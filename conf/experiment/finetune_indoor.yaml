# @package _global_
# Fine-tuning on synthesized indoor demos (the paper's generalization figure): experiment=finetune's settings on
# N indoor demos (20 % task-agnostic, as in the paper). One job per amount:
#   python train.py -m experiment=finetune_indoor checkpoint=<outdoor run>/checkpoints/last.ckpt \
#       data.synth.n_demos=10,20,40,80
# then evaluate them together with the zero-shot model (minutes = the duration of each run's demo file):
#   python eval.py suite=generalization checkpoints=[<outdoor ckpt>,<job0 ckpt>,<job1 ckpt>,...]
# What docs/findings/finetune-hallway.md measured: demos that start anywhere in the building (the walks of
# experiment=finetune) never show the way from the robot's room through the hallway, and the fine-tuned policy walks
# into the dividing wall; half of the walks start where a trial's robot starts, walked by the planner walker (a
# demonstrator who knows the building, as a person walking the demos does: the map-free operator finds the hallway in
# 9 of 25 indoor trials), and half of the windows replayed from the outdoor demos (without them Table I's hard falls
# from 14 of 25 to 0 after 20 indoor demos).
defaults:
  - finetune
  - _self_

data:
  # the synthesizer's cache names the walks' starts and who walks them, so this file and experiment=finetune's
  # (same count and seed, other walks) never meet under one name
  path: ${paths.data_dir}/sim/${.synth.env}_n${.synth.n_demos}_k${.synth.explore_fraction}_s${.synth.seed}_start${.synth.scene_start_prob}_${.synth.operator}.h5
  synth:
    env: indoor
    scene_start_prob: 0.5
    operator: planner

finetune:
  replay: 0.5
