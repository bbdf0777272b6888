# Parameters of the viden runner node (viden.deploy.ros2.PARAMETERS; docs/deploy.md#parameters), at the node's
# defaults. Copy this file, edit it for the robot, and pass it: params_file:=<copy> (launch) or
# --ros-args --params-file <copy> (ros2 run). Each value keeps the type of its default (string, integer, bool).
viden_policy:
  ros__parameters:
    # the policy
    artifact: ""                  # the exported folder (python deploy.py checkpoint=<ckpt> robot=<robot> out=<dir>)
    backend: onnx                 # onnx (no torch needed) | openvino | torchscript
    precision: fp32               # backend openvino: fp32 | bf16 (bfloat16; native on AMX / AVX-512 BF16 CPUs)
    robot: go2                    # conf/robot/<name>.yaml: go2, turtlebot3, handheld
    # RunnerSettings overrides, a YAML mapping in a string (conf/runner), e.g. "{monitor: {enabled: true}}",
    # "{stream_rate_hz: 15}"; candidates must be the artifact's: export with runner=selection for K = 8
    runner: ""
    threads: 2                    # ONNX Runtime threads
    spin: true                    # ORT worker threads busy-wait (false on cores shared with busier processes)
    cpus: ""                      # "0,1" pins the stepping thread and ORT's worker, one CPU each
    # inputs
    depth: /camera/depth/image_rect_raw   # sensor_msgs/Image 16UC1 (mm) or 32FC1 (m)
    detections: ""                # vision_msgs/Detection2DArray topic ("" = none)
    target: ""                    # geometry_msgs/PointStamped topic ("" = none)
    odom: /odom                   # nav_msgs/Odometry
    label: person                 # detection class followed ("" = any)
    rgb_width: 0                  # size of the image the boxes refer to (0 = the depth image)
    rgb_height: 0
    # outputs
    path: viden/path              # nav_msgs/Path of each frame's executed trajectory
    cmd_vel: /cmd_vel             # velocity commands at 30 Hz
    twist_stamped: false          # geometry_msgs/TwistStamped instead of Twist (Jazzy's diff_drive_controller)
    frame_id: base_link           # of the path and the stamped commands
    # QoS of the subscriptions
    qos_reliability: best_effort  # best_effort hears reliable and best-effort publishers; reliable only reliable
    qos_depth: 1                  # history depth (the node uses the newest message of each topic)
