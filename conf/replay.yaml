# python deploy.py replay bag=<bag> checkpoint=<ckpt> | artifact=<folder> [topics.depth=...] [robot=go2]
#     [video=mp4|gif|null] [viewer=rerun viewer.save=<file>.rrd]
defaults:
  - _self_
  - paths: default
  - robot: go2
  - runner: default        # conf/runner: the paper's runner (default), selection, monitor
  - viewer: null           # conf/viewer: rerun logs every frame (viewer=rerun; viewer.save=<file>.rrd)
  - hydra: default

task_name: replay
bag: ???
checkpoint: null          # eager PyTorch runner of a checkpoint, or
artifact: null            # an exported folder (deploy.py) run with `backend`
backend: onnx             # onnx | openvino | torchscript
precision: fp32           # openvino only: fp32 | bf16
threads: 2
spin: true                # ONNX Runtime threads busy-wait during a run (false on shared cores)
cpus: null                # e.g. [0, 1]: pin the ONNX runner, one CPU per thread
out: null                 # default: the Hydra run folder
topics:                   # as in the bag importer (viden.data.importers.rosbag.TopicMap)
  depth: /zedm/zed_node/depth/depth_registered
  odom: /zedm/zed_node/odom
  detections: null        # vision_msgs/Detection2DArray
  target: null            # geometry_msgs/PointStamped
label: person             # detection class to follow (null = any)
rgb_size: null            # [W, H] of the image the boxes refer to, when not the depth image
camera_height: null       # metres, for drawing; default the robot's
tolerance_s: 0.05         # detection <-> depth frame matching
max_frames: null
video: mp4                # mp4: replay.mp4 | gif: replay.gif | null: no video
