# Candidate selection (K = 8) and the collision monitor's stop and slow-down zones, scored against the depth
# points of the last 6 s (the operator's obstacle memory). The way out of a stop (monitor.escape_s, turning in
# place toward open space) stays off: measured on suite=stress it added collisions on the narrow level
# (docs/findings/safety-memory.md).
defaults:
  - default
  - _self_

candidates: 8
memory_s: 6.0
monitor:
  enabled: true
