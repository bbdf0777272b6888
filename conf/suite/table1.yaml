# Table I (paper section IV): easy / moderate / hard, 5 scenes x 5 runs = 25 trials per level.
# python eval.py checkpoint=<ckpt> suite=table1   (see viden.evaluation.suites for the format)
name: table1
kind: closed_loop
runs: 5
levels:
  easy:
    scenes: {_target_: viden.sim.suites.easy, seed: 0, n: 5}
  moderate:
    scenes: {_target_: viden.sim.suites.moderate, seed: 0, n: 5}
  hard:
    scenes: {_target_: viden.sim.suites.hard, seed: 0, n: 5}
# The paper's numbers (real Go2, %), by model name, shown beside ours.
published:
  viden: {label: ViDEN, easy: 100, moderate: 96, hard: 84}
  viden_simplified: {label: Simplified ViDEN, easy: 100, moderate: 88, hard: 72}
  viden_no_target: {label: ViDEN w/o target, easy: 80, moderate: 53, hard: 16}
  vint_relative: {label: ViNT, easy: 92, moderate: 60, hard: 20}
  bc_convmlp: {label: BC-ConvMLP, easy: 60, moderate: 48, hard: 12}
