# Table I on a fresh draw of scenes: seed 1, 10 scenes per level x 5 runs = 50 trials per level.
# A result that holds here too is not tuned to the 15 scenes of suite=table1.
# python eval.py checkpoint=<ckpt> suite=table1_s1
name: table1_s1
kind: closed_loop
runs: 5
levels:
  easy:
    scenes: {_target_: viden.sim.suites.easy, seed: 1, n: 10}
  moderate:
    scenes: {_target_: viden.sim.suites.moderate, seed: 1, n: 10}
  hard:
    scenes: {_target_: viden.sim.suites.hard, seed: 1, n: 10}
published:
  viden: {label: ViDEN, easy: 100, moderate: 96, hard: 84}
  viden_simplified: {label: Simplified ViDEN, easy: 100, moderate: 88, hard: 72}
  viden_no_target: {label: ViDEN w/o target, easy: 80, moderate: 53, hard: 16}
  vint_relative: {label: ViNT, easy: 92, moderate: 60, hard: 20}
  bc_convmlp: {label: BC-ConvMLP, easy: 60, moderate: 48, hard: 12}
