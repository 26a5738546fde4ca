rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  duration:
    nanoseconds: 975000000
  message_count: 41
  relative_file_paths:
  - fixture_v4_sqlite3_0.db3
  starting_time:
    nanoseconds_since_epoch: 1600000000123456789
  storage_identifier: sqlite3
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: /fixture/latched
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability:\
        \ 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n\
        \    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n\
        \    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
      serialization_format: cdr
      type: std_msgs/msg/String
  - message_count: 20
    topic_metadata:
      name: /fixture/numbers
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n\
        \    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n\
        \    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
  - message_count: 20
    topic_metadata:
      name: /fixture/imu
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 2\n  durability:\
        \ 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n\
        \    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n\
        \    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
  version: 4
