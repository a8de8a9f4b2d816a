rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 31778426456
  starting_time:
    nanoseconds_since_epoch: 1797205156187972609
  message_count: 62419
  topics_with_message_count:
  - topic_metadata:
      name: /backhoe/bucket/pose
      type: geometry_msgs/msg/PoseStamped
      serialization_format: cdr
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
    message_count: 5751
  - topic_metadata:
      name: /backhoe/bucket/state
      type: backhoe_interfaces/msg/BucketState
      serialization_format: cdr
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: RIHS01_7e5bea4399c928b509fe2893d1a939ffffc3bc5266455467d559c54c1fbc6795
    message_count: 5751
  - topic_metadata:
      name: /backhoe/cylinders/command
      type: backhoe_interfaces/msg/CylinderCommand
      serialization_format: cdr
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: RIHS01_58c09be984384df3594bff10df1f01fe0601e54569031fbe6775a42d4b3c7bd2
    message_count: 6716
  - topic_metadata:
      name: /backhoe/cylinders/state
      type: backhoe_interfaces/msg/CylinderState
      serialization_format: cdr
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: RIHS01_71f8a4b8dc75f6f226a3f21f255d08d10ba726686dd49cc0adaff795c17ce91e
    message_count: 5751
  - topic_metadata:
      name: /backhoe/estop
      type: std_msgs/msg/Bool
      serialization_format: cdr
      offered_qos_profiles: '[]

        '
      type_description_hash: RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9
    message_count: 0
  - topic_metadata:
      name: /backhoe/joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles: '[]

        '
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 5751
  - topic_metadata:
      name: /backhoe/markers
      type: visualization_msgs/msg/MarkerArray
      serialization_format: cdr
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions:\
        \ false\n"
      type_description_hash: RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf
    message_count: 310
  - topic_metadata:
      name: /backhoe/sim/bucket/state
      type: backhoe_interfaces/msg/BucketState
      serialization_format: cdr
      offered_qos_profiles: '[]

        '
      type_description_hash: RIHS01_7e5bea4399c928b509fe2893d1a939ffffc3bc5266455467d559c54c1fbc6795
    message_count: 5751
  - topic_metadata:
      name: /backhoe/sim/joint_states
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles: '[]

        '
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
    message_count: 5751
  - topic_metadata:
      name: /backhoe/teleop/target
      type: backhoe_interfaces/msg/BucketState
      serialization_format: cdr
      offered_qos_profiles: '[]

        '
      type_description_hash: RIHS01_7e5bea4399c928b509fe2893d1a939ffffc3bc5266455467d559c54c1fbc6795
    message_count: 2010
  - topic_metadata:
      name: /diagnostics
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability:\
        \ 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions:\
        \ false\n- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n\
        \    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec:\
        \ 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n\
        - history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n\
        \    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n\
        \    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec:\
        \ 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n"
      type_description_hash: RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
    message_count: 97
  - topic_metadata:
      name: /haptic/enable
      type: std_msgs/msg/Bool
      serialization_format: cdr
      offered_qos_profiles: '[]

        '
      type_description_hash: RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9
    message_count: 5991
  - topic_metadata:
      name: /haptic/force_feedback
      type: geometry_msgs/msg/WrenchStamped
      serialization_format: cdr
      offered_qos_profiles: '[]

        '
      type_description_hash: RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
    message_count: 6799
  - topic_metadata:
      name: /haptic/pose
      type: geometry_msgs/msg/PoseStamped
      serialization_format: cdr
      offered_qos_profiles: '[]

        '
      type_description_hash: RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
    message_count: 5990
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - dig_cycle_teleop_jd47_0.mcap
  files:
  - path: dig_cycle_teleop_jd47_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797205156187972609
    duration:
      nanoseconds: 31778426456
    message_count: 62419
  custom_data: {}
  ros_distro: jazzy
