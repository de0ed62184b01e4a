rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 195000000000
  files:
  - duration:
      nanoseconds: 195000000000
    message_count: 196
    path: ece15_bag.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 196
  relative_file_paths:
  - ece15_bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 196
    topic_metadata:
      name: /cycle/speed_ref
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/TwistStamped
      type_description_hash: 
        RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
  version: 9
