rosbag2_bagfile_information:
  version: 6
  storage_identifier: mcap
  duration:
    nanoseconds: 975000000
  starting_time:
    nanoseconds_since_epoch: 1600000000123456789
  message_count: 41
  topics_with_message_count:
    - topic_metadata:
        name: /fixture/latched
        type: std_msgs/String
        serialization_format: cdr
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
      message_count: 1
    - topic_metadata:
        name: /fixture/numbers
        type: std_msgs/Float64MultiArray
        serialization_format: cdr
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
      message_count: 20
    - topic_metadata:
        name: /fixture/imu
        type: sensor_msgs/Imu
        serialization_format: cdr
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 2\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
      message_count: 20
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - fixture_v6_0.mcap
  files:
    - path: fixture_v6_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1600000000123456789
      duration:
        nanoseconds: 975000000
      message_count: 41
  custom_data: ~
