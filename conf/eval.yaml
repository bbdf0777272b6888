# python eval.py checkpoint=<ckpt> suite=<table1|robustness|generalization|offline|path/to/scenes> [robot=go2]
defaults:
  - _self_
  - paths: default
  - robot: go2
  - hydra: default

task_name: eval
seed: 0
# One checkpoint, or several in one table with checkpoints=[a.ckpt,b.ckpt].
checkpoint: null
checkpoints: []
suite: table1
