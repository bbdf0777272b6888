# The deploy runner's options beyond the paper (viden.deploy.selection); these defaults are the paper's runner:
# one DDIM sample per frame, no selection, no monitor. runner=selection / runner=monitor are the presets;
# any RunnerSettings field may be added too, e.g. +runner.goal_lambda=2.0.
# The camera stream's frame rate, where the robot's camera is known (null = not checked): a stream slower than the
# demonstrations the policy was trained on (the checkpoint's recorded rate_hz) is refused. Bag replay measures it.
stream_rate_hz: null
candidates: 1               # K plans sampled per frame as one batch; > 1 turns candidate selection on
selection:                  # how one of K candidates is chosen (SelectionParams)
  margin: 0.1               # m beyond the robot's radius that the executed path keeps to every depth point
  min_height: 0.05          # m above the floor: lower depth points are floor
  max_height: 1.5           # m: higher ones are overhangs the robot passes under
  target_clearance: 0.6     # m: depth points this close to the target are the person, not an obstacle
  hysteresis: 0.3           # m of goal distance a candidate on the other side of the previous choice pays (with a goal)
  commit_steps: 0           # all rejected: 0 stops; N > 0 drives the clearest if its first N waypoints keep the radius
  prefer: goal              # among the clear ones: goal (the one ending nearest the goal) | policy (the candidates'
                            # medoid, whatever the goal: selection only vetoes) | sample (the first candidate, the
                            # paper runner's plan, unless it is rejected; then the others' medoid)
monitor:                    # collision monitor on the executed trajectory (MonitorParams; nav2 semantics)
  enabled: false
  stop: {ahead: 0.15, behind: 0.0, side: 0.0}      # m beyond the footprint; or {polygon: [[x, y], ...]}
  slowdown: {ahead: 0.6, behind: 0.0, side: 0.1}
  min_points: 3             # depth points inside a zone that trigger it
  slowdown_ratio: 0.5       # speed factor inside the slow-down zone
  escape_s: 0.0             # s blocked during which the robot turns in place toward open space before it stops
  escape_reach: 2.0         # m of free travel along a bearing that counts as open
  progress_s: 0.0           # s within which the robot must get progress_m on while its goal is the remembered
  progress_m: 0.5           # detection (the person out of view), or the detection is forgotten (0 = no check)
  progress_near: 1.5        # m: only a remembered spot this near is checked (where the policy slows to arrive)
  search_progress_s: 0.0    # s within which the robot must get progress_m on while a ViDEN-M searches, or its search
                            # point is given up: look around, then a new one ahead (0 = no check: kept till reached)
# Seconds of depth scan points that selection and the monitor remember, moved by odometry (0 = the current frame
# only): a wall that has left the camera's view as the robot turns round its end still counts.
memory_s: 0.0
memory_hold_m: 0.0          # with memory_s > 0: older points are kept until the robot has moved this far (m) since
                            # they were seen
memory_clear_m: 0.0         # with memory_s > 0: remembered points the current depth frame sees through by more
                            # than this (m) are forgotten: inside the view the current frame decides (0 = off)
# Beyond the paper: a sighting this many metres nearer than the last remembered one (and farther from it than a
# person walks meanwhile) is taken for something in front of the person (the box's nearest depth is a tree that
# hides part of them) and counts as no detection. null = the checkpoint's data.target_gate_m (its training rule).
target_gate_m: null
