rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    viden.camera_height_m: '0.398'
    viden.source: 'viden.deploy.sample: frames 10-49 of demo 0 of seed 0 (viden synth
      v6, outdoor_1485405855_0)'
  duration:
    nanoseconds: 3904000000
  files:
  - duration:
      nanoseconds: 3904000000
    message_count: 160
    path: zedm_walk.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000001002000000
  message_count: 160
  relative_file_paths:
  - zedm_walk.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000001002000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 40
    topic_metadata:
      name: /zedm/zed_node/odom
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 40
    topic_metadata:
      name: /detections
      offered_qos_profiles: []
      serialization_format: cdr
      type: vision_msgs/msg/Detection2DArray
      type_description_hash: 
        RIHS01_214274120007f4a683866481336b70310268cfa107aebe9d594a6acf75bda968
  - message_count: 40
    topic_metadata:
      name: /zedm/zed_node/depth/camera_info
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CameraInfo
      type_description_hash: 
        RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
  - message_count: 40
    topic_metadata:
      name: /zedm/zed_node/depth/depth_registered
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  version: 9
