# Table II (paper section IV): hard scenes under a disturbance, 3 scenes x 5 runs = 15 trials each.
name: robustness
kind: closed_loop
runs: 5
levels:
  low_light:
    scenes: {_target_: viden.sim.suites.robustness, seed: 0}
    prefix: lowlight_
  pushes:
    scenes: {_target_: viden.sim.suites.robustness, seed: 0}
    prefix: push_
  dynamic_obstacles:
    scenes: {_target_: viden.sim.suites.robustness, seed: 0}
    prefix: dynamic_
published:
  viden: {label: ViDEN, low_light: 73, pushes: 30, dynamic_obstacles: 80}
