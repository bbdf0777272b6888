# @package _global_
# One round of student-driven demos (viden.demos.student, beyond the paper): the checkpoint drives parts of new
# walks, the operator takes over where it stops, after its segment or before it comes too close to an obstacle,
# and the checkpoint is fine-tuned on those demos (only the operator's steps are labels) beside its own, replayed:
#   python train.py experiment=dagger checkpoint=<run>/checkpoints/last.ckpt
# The new demos belong to that checkpoint, so they are written into the run's own folder. For a checkpoint trained
# on passage demos, add the same data.synth.passage_prob (docs/training.md, "Student-driven demos"). The dose is
# docs/findings/student-driven-demos.md's larger one: 150 demos, every walk begun by the student, 3 epochs (with
# 100 demos, start_prob 0.5, rate 0.1 and 2 epochs a round changed nothing measurable).
defaults:
  - finetune
  - _self_

data:
  path: ${paths.output_dir}/student_demos.h5
  batch_size: 64
  turn_weight: 1.0
  synth:
    env: outdoor
    n_demos: 150
    seed: 2                 # not the outdoor dataset's (0) nor the fine-tuning demos' (1) seed stream
    workers: 2
    scene_start_prob: 0.5
    student:
      checkpoint: ${finetune.checkpoint}
      start_prob: 1.0
      rate: 0.2

finetune:
  replay: 0.5

module:
  optimizer:
    lr: 3.0e-4

trainer:
  max_epochs: 3
