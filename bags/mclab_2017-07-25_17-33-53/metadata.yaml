rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  relative_file_paths:
  - mclab_2017-07-25_17-33-53_0.mcap
  duration:
    nanoseconds: 27410642944
  starting_time:
    nanoseconds_since_epoch: 1500981151946116096
  message_count: 5484
  topics_with_message_count:
  - topic_metadata:
      name: /csad/qualisys/pose
      type: geometry_msgs/msg/PoseStamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 200
        reliability: reliable
        durability: volatile
        deadline:
          sec: 2147483647
          nsec: 4294967295
        lifespan:
          sec: 2147483647
          nsec: 4294967295
        liveliness: automatic
        liveliness_lease_duration:
          sec: 2147483647
          nsec: 4294967295
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
    message_count: 2742
  - topic_metadata:
      name: /csad/control/tau
      type: geometry_msgs/msg/WrenchStamped
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 200
        reliability: reliable
        durability: volatile
        deadline:
          sec: 2147483647
          nsec: 4294967295
        lifespan:
          sec: 2147483647
          nsec: 4294967295
        liveliness: automatic
        liveliness_lease_duration:
          sec: 2147483647
          nsec: 4294967295
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
    message_count: 2742
  compression_format: ''
  compression_mode: ''
  files:
  - path: mclab_2017-07-25_17-33-53_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1500981151946116096
    duration:
      nanoseconds: 27410642944
    message_count: 5484
  custom_data: null
  ros_distro: jazzy
