# python deploy.py checkpoint=<ckpt> robot=<go2|turtlebot3|...> [bench=true]
# python deploy.py replay bag=<bag> ...  (see conf/replay.yaml)
defaults:
  - _self_
  - paths: default
  - robot: go2
  - runner: default        # conf/runner: the paper's runner (default), selection, monitor
  - hydra: default

task_name: deploy
seed: 0
checkpoint: ???
bench: false
out: null                     # artifact folder; default the Hydra run folder
force: false                  # write over an out folder that holds another export or other files
ema: true                     # export the EMA weights when the checkpoint has them
formats: [onnx, torchscript]  # + openvino: convert the ONNX graphs to OpenVINO IR now (else at its first load)
threads: 2                    # CPU threads of the bench
spin: true                    # ONNX Runtime threads busy-wait during a run (false on shared cores)
cpus: null                    # e.g. [0, 1]: pin the bench's ONNX runner, one CPU per thread
