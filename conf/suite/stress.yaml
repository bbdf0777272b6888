# The stress suite (beyond the paper, viden.sim.stress): levels that a map-free reactive controller does not
# ace, each solvable by the privileged planner; 5 scenes x 5 runs = 25 trials per level (seven levels).
# python eval.py checkpoint=<ckpt> suite=stress        (checkpoint=reactive / planner: the reference rows)
name: stress
kind: closed_loop
runs: 5
levels:
  clutter:
    scenes: {_target_: viden.sim.stress.clutter, seed: 0, n: 5}
  trap:
    scenes: {_target_: viden.sim.stress.trap, seed: 0, n: 5}
  narrow:
    scenes: {_target_: viden.sim.stress.narrow, seed: 0, n: 5}
  low:
    scenes: {_target_: viden.sim.stress.low, seed: 0, n: 5}
  hidden:
    scenes: {_target_: viden.sim.stress.hidden, seed: 0, n: 5}
  bystander:
    scenes: {_target_: viden.sim.stress.bystander, seed: 0, n: 5}
  # the hedge search: the scenes Table I's hard level drew before it followed the paper's words
  search:
    scenes: {_target_: viden.sim.stress.search, seed: 0, n: 5}
