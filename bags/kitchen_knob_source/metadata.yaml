rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ros_difftransfer.kind: demo
    ros_difftransfer.task: kitchen_knob
  duration:
    nanoseconds: 6000000000
  files:
  - duration:
      nanoseconds: 6000000000
    message_count: 151
    path: kitchen_knob_source_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1798139039464182347
  message_count: 151
  relative_file_paths:
  - kitchen_knob_source_0.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1798139039464182347
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: /difftransfer/actions
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: difftransfer_interfaces/msg/ActionSequence
      type_description_hash: 
        RIHS01_6543369703e1d57609d1a97c1bd195b3d810669b37e3a1ea516dbf41ed4e30b6
  - message_count: 150
    topic_metadata:
      name: /joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
