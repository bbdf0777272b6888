# Candidate selection (K = 8) and the collision monitor's stop and slow-down zones.
defaults:
  - default
  - _self_

candidates: 8
monitor:
  enabled: true
