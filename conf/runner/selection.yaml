# Candidate selection: 8 plans per frame, the one that clears the depth points and gets nearest the goal.
defaults:
  - default
  - _self_

candidates: 8
