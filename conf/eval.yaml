# python eval.py checkpoint=<ckpt> suite=<table1|robustness|generalization|offline> [robot=go2]
# Own courses: suite=scenes suite.path=<scene file | folder of scene files | suite YAML>.
defaults:
  - _self_
  - suite: table1
  - paths: default
  - robot: go2
  - detector: sim
  - runner: default       # conf/runner: the deploy runner's options for every row (paper | selection | monitor)
  - viewer: null          # conf/viewer: rerun logs every closed-loop trial (viewer=rerun; viewer.save=<file>.rrd)
  - hydra: default

task_name: eval
seed: 0
# One checkpoint, or several in one table with checkpoints=[a.ckpt,b.ckpt]. Reference policies by name
# (viden.evaluation.reference): "straight" drives straight ahead at the robot's max speed (a sanity check of
# the scorer), "reactive" is the classical depth-only controller (what the observation alone allows;
# "reactive_forward" and "reactive_farthest" search without memory of where they began),
# "goal_only" heads straight for the person with no avoidance (where it succeeds, the obstacles did not decide),
# "planner" the privileged shortest path (knows the map: the ceiling).
checkpoint: null
checkpoints: []
# The reactive reference rows' own parameters (viden.demos.reactive.ReactiveParams overrides), e.g.
# 'reference={scan_memory_s:1.0}': how long the controller remembers what it saw.
reference: null
# The suite is the config group conf/suite (levels -> scene generators or paths; see viden.evaluation.suites).
runs: null            # runs per scene of every level (null = the suite's)
max_scenes: null      # at most this many scenes per level (null = all)
workers: null         # trial processes (null = min(2, CPUs))
# The deploy runner's backend: eager (the checkpoint in PyTorch), onnx (exported once per checkpoint, as deploy.py
# ships it; several times faster on a CPU, outputs within ~1e-4 of eager) or openvino (the same export's ONNX graphs
# in OpenVINO, converted once and cached beside them; see docs/deploy.md#which-backend).
backend: onnx
# openvino only: fp32, or bf16 (bfloat16 inference: its plans differ from eager's, and its Table I is not measured
# yet; docs/deploy.md#which-backend).
precision: fp32
# backend=onnx keeps each export here, one per checkpoint file (by its sha256), runner options and robot: evaluating
# the same checkpoint again exports nothing (null: export into this run's folder, artifacts/m<i>, every time).
# Remove the folder after changing the model or export code.
artifact_cache: ${paths.log_dir}/artifact_cache
# Run an already exported folder (deploy.py's out, or an entry of artifact_cache) instead of checkpoint(s): one
# row, with the runner options it was exported with, for the robot it was exported for.
artifact: null
# One row per checkpoint and runner option set, side by side: e.g.
# 'rows=[{},{candidates:8},{candidates:8,monitor:{enabled:true}}]' (each merged over `runner`); [] = one row.
rows: []
# DDIM start noise of each plan: fresh (a new draw every frame, as the runner on the robot) or episode (one draw
# held for the episode: similar views give similar plans instead of hopping between the plan's modes).
noise: fresh
gifs: 3               # rollout videos per model, in gifs/: the first run of the first scene of the first N levels
video: mp4            # their format: mp4 (H.264) | gif
trajectory_plots: true  # top-down trajectories per scene (PNG)
progress: true        # tqdm bar over trials
# resume=true: run only the trials this run folder's trials.jsonl lacks (a killed evaluation started again with
# the same command and folder, e.g. hydra.run.dir=outputs/t1 or a sweep's hydra.sweep.dir), nothing when its
# results.json holds this evaluation already.
resume: false
# Generalization: fine-tuning minutes of each checkpoint, aligned with checkpoints; null = from each run's
# config (finetune.minutes, else the duration of its fine-tuning demo file; no finetune block = 0 min).
minutes: null
offline:
  path: null          # demo file to score (null = the checkpoint's validation demos)
  steps: null         # score the first N predicted steps (null = the whole horizon)
  max_windows: 512    # evenly spaced subsample of the windows
  batch_size: 32
  # Input ablations scored on the same windows (viden.evaluation.offline.ABLATIONS): what the policy relies on,
  # e.g. offline.ablations=[depth_swapped,depth_mirrored,goal_masked,no_targets,context_frozen];
  # a ViDEN-M's memory inputs: raster_cleared, search_hidden
  ablations: []
