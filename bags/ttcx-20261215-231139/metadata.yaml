rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 0
  files:
  - duration:
      nanoseconds: 0
    message_count: 0
    path: ttcx-20261215-231139.mcap
    starting_time:
      nanoseconds_since_epoch: 9223372036854775807
  message_count: 0
  relative_file_paths:
  - ttcx-20261215-231139.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 9223372036854775807
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 0
    topic_metadata:
      name: /ttcx/network
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: ttcx_msgs/msg/NetworkDescription
      type_description_hash: 
        RIHS01_427116d971da11792c1a400ca41cd37b4c417c96af51886e4871f76f74f71c52
  - message_count: 0
    topic_metadata:
      name: /ttcx/observations
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: ttcx_msgs/msg/CameraObservation
      type_description_hash: 
        RIHS01_7c8b1758ca193db45d60ba8cf430acc4690cd26864806dcd089e2421e2a68c06
  - message_count: 0
    topic_metadata:
      name: /ttcx/ground_truth
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: ttcx_msgs/msg/LinkState
      type_description_hash: 
        RIHS01_55e3189698dd8c9bf75574ad3d0bac4b545d3eb616d810742da4ff2c1d4682fe
  - message_count: 0
    topic_metadata:
      name: /ttcx/fused_state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: ttcx_msgs/msg/LinkState
      type_description_hash: 
        RIHS01_55e3189698dd8c9bf75574ad3d0bac4b545d3eb616d810742da4ff2c1d4682fe
  - message_count: 0
    topic_metadata:
      name: /ttcx/forecast
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: ttcx_msgs/msg/LinkForecast
      type_description_hash: 
        RIHS01_8f8290ff2ef04efec12b25995b7884292e698579e9b08b3fa0f3756fd3bb8bb0
  - message_count: 0
    topic_metadata:
      name: /ttcx/camera_actions
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: ttcx_msgs/msg/CameraAction
      type_description_hash: 
        RIHS01_739db4d3df8b3fe2e16561851223939b0865b1980433f9a58756c32827f050c9
  - message_count: 0
    topic_metadata:
      name: /ttcx/camera_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 200
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: ttcx_msgs/msg/CameraState
      type_description_hash: 
        RIHS01_99b03077c320403def4ff5ca1105b7c33b8641fe942dd021e258f0235a275de7
  - message_count: 0
    topic_metadata:
      name: /ttcx/route
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 100
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: ttcx_msgs/msg/RouteRecommendation
      type_description_hash: 
        RIHS01_0388772de25f69598619d5788fbb0f6158a87fffe6322ec790fb8541608d29dd
  - message_count: 0
    topic_metadata:
      name: /clock
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 100
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  version: 9
