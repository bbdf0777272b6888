# python deploy.py checkpoint=<ckpt> robot=<go2|turtlebot3|...> [bench=true]
defaults:
  - _self_
  - paths: default
  - robot: go2
  - hydra: default

task_name: deploy
seed: 0
checkpoint: ???
bench: false
