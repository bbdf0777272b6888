# Candidate selection (K = 8) and the collision monitor's stop and slow-down zones, scored against the depth
# points of the last 6 s (the operator's obstacle memory), with a way out of a stop: up to 3 s of turning in
# place toward open space before the stop is reported.
defaults:
  - default
  - _self_

candidates: 8
memory_s: 6.0
monitor:
  enabled: true
  escape_s: 3.0
