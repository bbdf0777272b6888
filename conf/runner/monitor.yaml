# Candidate selection (K = 8) and the collision monitor's stop and slow-down zones, scored against the depth
# points of the last 6 s (the operator's obstacle memory), held until the robot has travelled 0.5 m since they
# were seen and forgotten where the current frame sees through them, with a fallback through a tight gap (all
# candidates within the margin: the clearest one is driven when its first 5 waypoints keep the bare radius) and
# a way out of a stop: up to 3 s of turning in place toward open space before the stop is reported, and a progress
# check on a remembered goal: a robot that has not got 0.5 m on in 2 s while it steers for where the person was last
# seen forgets that spot and searches. What each part does on suite=stress: docs/findings/safety-memory.md.
defaults:
  - default
  - _self_

candidates: 8
selection:
  commit_steps: 5
memory_s: 6.0
memory_hold_m: 0.5
memory_clear_m: 0.15
monitor:
  enabled: true
  escape_s: 3.0
  progress_s: 2.0
