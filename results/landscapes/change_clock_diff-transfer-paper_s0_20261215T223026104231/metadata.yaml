rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ros_difftransfer.kind: result
    ros_difftransfer.method: diff-transfer-paper
    ros_difftransfer.task: change_clock
  duration:
    nanoseconds: 1500000000
  files:
  - duration:
      nanoseconds: 1500000000
    message_count: 457
    path: change_clock_diff-transfer-paper_s0_20261215T223026104231_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797373826157989796
  message_count: 457
  relative_file_paths:
  - change_clock_diff-transfer-paper_s0_20261215T223026104231_0.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1797373826157989796
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: /difftransfer/source_actions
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
  - message_count: 1
    topic_metadata:
      name: /difftransfer/path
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
      type: difftransfer_interfaces/msg/TransferPath
      type_description_hash: 
        RIHS01_b43274315404bd60ccdbfd38f417159b8f3ffe7018cd1ed2211a535b99fdddad
  - message_count: 3
    topic_metadata:
      name: /difftransfer/progress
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
      type: difftransfer_interfaces/msg/PathHop
      type_description_hash: 
        RIHS01_c258fa7b4b99c9d90dc6fb88354c3664afa3ae2772b3a02aa3ed87177df676f3
  - message_count: 1
    topic_metadata:
      name: /difftransfer/summary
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
      type: difftransfer_interfaces/msg/TransferSummary
      type_description_hash: 
        RIHS01_0970237a52f4b163bda1033f749e4a1c5aa044eeda53088095dde7c4f65d89dd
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
  - message_count: 150
    topic_metadata:
      name: /tf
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
      type: tf2_msgs/msg/TFMessage
      type_description_hash: 
        RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087
  - message_count: 150
    topic_metadata:
      name: /difftransfer/scene_markers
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
      type: visualization_msgs/msg/MarkerArray
      type_description_hash: 
        RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf
  version: 9
