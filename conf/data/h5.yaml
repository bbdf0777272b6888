# Training windows of any demo file(s): python train.py data=h5 data.path=data/my_demos.h5
# (a list of files also works: data.path='[a.h5,b.h5]'). Builds viden.data.datamodule.DemoDataModule.
_target_: viden.data.datamodule.DemoDataModule
_convert_: all
path: ???
image_size: [96, 96]        # (H, W) given to the policy; other file resolutions are resized
context: 4                  # C past frames besides the current one
spacing: 1                  # frames between context frames
horizon: 32                 # h label steps (one per frame)
min_future: 8               # fewest real (unpadded) label steps per window
goal_lambda: 2.5            # lambda, metres: intermediate goal distance cap
memory_max_age: 10.0        # seconds; older last detections give "no memory" (null = no limit)
target_gate_m: 0.0          # beyond the paper: > 0 drops sightings this much nearer than the remembered one (and
                            #   farther from it than a person walks): an occluder in front of the person (0 = off)
max_depth: 10.0             # metres mapped to 1.0
val_fraction: 0.1           # of demos (per task), split by demo
explore_fraction: 0.2       # kappa: share of task-agnostic demos in the training demos (null = as in the file)
seed: ${seed}
batch_size: 64
num_workers: 0
persistent_workers: true
pin_memory: null            # null = only with CUDA
cache: false                # load all depth into memory before the workers fork (small datasets)
fit_normalizer: true
normalizer_windows: 20000
turn_weight: 0.0            # windows whose label turns away (> turn_threshold m at step 16) drawn 1 + this as often
turn_threshold: 0.3
near_weight: 0.0            # beyond the paper: windows whose label passes within near_clearance m of the depth's
near_clearance: 1.0         #   obstacle points get this much more sampling weight (NavDP's proximity; 0 = off)
near_camera_height: 0.4     # m above the floor, for demos without a camera_height attribute (imported recordings)
still_weight: 1.0           # beyond the paper: sampling weight of windows whose label stands still on the way
                            #   (the operator stuck in a pocket till its goal changes; 0 = never drawn, 1 = as all)
memory: null                # ViDEN-M's inputs (model=viden_m sets it to the model's memory_inputs; null = the paper's)
replay: []                  # demo files replayed beside data.path's (experiment=finetune sets them: finetune.replay)
replay_share: 0.0           # share of the training windows drawn from data.replay (0 = none)
augment:
  _target_: viden.data.augment.Augment
  rotate_p: 0.5
  rotate_deg: 5.0
  crop_p: 0.5
  crop_min_scale: 0.85
  blur_p: 0.2
  blur_sigma: 1.0
  rect_p: 0.2
  rect_count: 2
  rect_max_frac: 0.25
  dropout_p: 0.2
  dropout_frac: 0.05
  jitter_p: 0.1
  mirror_p: 0.0             # beyond the paper: mirror whole samples left-right (viden.data.augment.mirror_sample)
synth: null                 # the synthesizer's arguments (data=sim; experiments set n_demos)
synthesize: false           # never write data.path: a missing file is an error (data=sim: true)
