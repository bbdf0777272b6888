# The simulator's synthetic dataset; prepare_data() synthesizes the file when it is missing or was written by
# another synthesizer version (viden.demos.synth.synthesize(path, **synth)). The file name carries the demo count,
# kappa, seed and environment; a file this version made with other options (hedge_prob, the detector, ...) is
# refused, never replaced: give such a run its own data.path. data=h5 never writes its data.path.
defaults:
  - h5
  - _self_

path: ${paths.data_dir}/sim/${.synth.env}_n${.synth.n_demos}_k${.synth.explore_fraction}_s${.synth.seed}.h5
cache: true
synthesize: true            # path is the synthesizer's cache under data/sim/
synth:
  n_demos: 120              # the paper's N
  explore_fraction: 0.2     # share of task-agnostic demos synthesized (>= data.explore_fraction)
  env: outdoor
  seed: 0
  workers: 1
  detector: ${detector}     # conf/detector/sim.yaml: the closed loop's detector too
  scene_start_prob: 0.0     # share of walks to the human started at their scene's robot start
  operator: reactive        # who walks: reactive (by what the camera sees) | planner (privileged, whole map)
  look_s: 4.0               # s the reactive operator turns on the spot where a search leads nowhere (0: walks on)
  hedge_prob: 0.35          # chance of a hedge row with a narrow gap in an outdoor scene (0.35: ~18 % of them)
  search: kept              # where the reactive operator searches: kept (a point set ahead, kept) | ahead | farthest
  passage_prob: 0.0         # share of outdoor scenes drawn as the hard level's kind (a corridor, a low hedge beyond),
                            # their walks to the human started where a hard trial starts
  look_away_rate: 0.0       # beyond the paper: per s while the human is remembered out of view, the chance the
                            # reactive operator looks away (a 50-110 deg turn) and turns back (0 = never)
  student:                  # a trained policy that drives parts of the walks, the operator taking over
    checkpoint: null        # (viden.demos.student): its checkpoint; null = the operator walks alone
    rate: 0.1               # per second, the chance that a student segment begins
    start_prob: 0.5         # the chance that a walk begins with one
    drive_s: [1.0, 3.0]     # s a segment lasts, unless the policy stops or comes within takeover_m of an obstacle
    takeover_m: 0.45        # m
    robot: go2              # whose limits the policy's plans keep
    ema: true
