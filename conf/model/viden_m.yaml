# @package _global_
# ViDEN-M (beyond the paper): experiment=cpu's ViDEN (model=viden_cpu) with two more inputs, each computed from
# what a robot has, its depth stream and odometry, alike in the training windows and in the runner
# (viden.scanmemory): the obstacle memory (the depth's scan points of the last memory_s seconds, carried by
# odometry and rasterised around the robot; one more token through a small CNN) and the search state (the
# operator's goal rule run on the detections and odometry: while it neither sees nor remembers the target, the
# point its search heads for, or its own place while it looks around; one more token).
# python train.py experiment=cpu model=viden_m; ablations: model.config.memory_inputs.raster=false (search alone),
# model.config.memory_inputs.search=false (raster alone), model.config.memory_inputs.memory_s=1|3|6.
defaults:
  - /model/viden_cpu@_global_
  - _self_

model:
  config:
    memory_inputs:
      raster: true
      memory_s: 6.0          # s of scan points kept (the operator's controller: 6 s)
      grid: {ahead: 6.0, behind: 2.0, side: 4.0, cell: 0.25}   # m: a 32 x 32 raster around the robot
      min_height: 0.05       # m: the band above the floor that is an obstacle (viden.scan.depth_scan)
      max_height: 1.5
      search: true
      search_distance: 6.0   # m ahead of the robot where a search point is set (the operator's)
      look_s: 4.0            # s it looks around at a search point (the operator's)
      target_memory_s: 10.0  # s it heads for the last sighting (the operator's)
      stop_distance: 0.5     # m from the target where its walk ends (the operator's)
    raster_channels: [16, 32, 64, 64]

data:
  memory: ${model.config.memory_inputs}
