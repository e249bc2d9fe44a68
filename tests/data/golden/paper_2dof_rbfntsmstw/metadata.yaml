rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    controller_params: "rbfntsm_controller:\n  ros__parameters:\n    law: rbfntsmstw\n\
      \    joints:\n    - joint1\n    - joint2\n    period: 0.01\n    gamma_p: 11\n\
      \    gamma_q: 9\n    lambda:\n    - 1.1\n    - 2.0\n    mbar:\n    - 16.5519\n\
      \    - 10.526\n    - 10.526\n    - 7.2\n    acceleration_filter: 0.0\n    effort_limits:\n\
      \    - 600.0\n    - 400.0\n    effort_rate_limit: []\n    ntsmc:\n      k_sw:\n\
      \      - 10.5\n      - 21.5\n    stw:\n      alpha:\n      - 2.0\n      - 2.0\n\
      \      beta:\n      - 5.0\n      - 5.0\n    rbfntsmstw:\n      nodes1:\n   \
      \   - 18\n      - 15\n      nodes2:\n      - 25\n      - 25\n      sigma1:\n\
      \      - 0.2\n      - 0.2\n      sigma2:\n      - 0.2\n      - 0.2\n      delta1:\n\
      \      - 40.0\n      - 0.4\n      delta2:\n      - 15.0\n      - 2.0\n     \
      \ centre_range:\n      - -1.0\n      - 1.0\n      centre_layout: diagonal\n\
      \      input_pairing: wrap\n      leakage: 0.0\n      weight_limit: 0.0\n  \
      \  tdc:\n      kp:\n      - 100.0\n      - 100.0\n      kd:\n      - 20.0\n\
      \      - 20.0\n    ctc:\n      kp:\n      - 100.0\n      - 100.0\n      kd:\n\
      \      - 20.0\n      - 20.0\n    pid:\n      kp:\n      - 1000.0\n      - 1000.0\n\
      \      ki:\n      - 200.0\n      - 200.0\n      kd:\n      - 20.0\n      - 20.0\n\
      \      k_ff:\n      - 0.0\n      - 0.0\n      i_clamp: []\n    rbfntsmstw_plus:\n\
      \      grid: 5\n      sigma: 1.0\n      input_scale: 0.3\n      stw_gain: 20.0\n\
      \      delta1: 10000.0\n      delta2: 10000.0\n      leakage: 1.0\n      weight_limit:
      0.0\n      input_pairing: wrap\n    allow_partial_joints_goal: false\n    allow_nonzero_velocity_at_trajectory_end:
      true\n    action_monitor_rate: 20.0\n    constraints:\n      stopped_velocity_tolerance:
      0.01\n      goal_time: 0.0\n      joint1:\n        trajectory: 0.2\n       \
      \ goal: 0.0\n      joint2:\n        trajectory: 0.2\n        goal: 0.0\n   \
      \ robot_description: ''\n    allow_unlimited_effort: false\n    position_limits:\n\
      \      lower: []\n      upper: []\n    velocity_limits: []\n    safe_state:
      hold\n    plausibility:\n      position_margin: 0.1\n      velocity_margin:
      0.5\n      max_position: 1000.0\n      max_speed: 20.0\n      future_stamp_tolerance:
      0.5\n    watchdog:\n      still_position: 0.002\n      windup_effort: 0.2\n\
      \      stall_time: 0.3\n    max_trajectory_points: 10000\n    max_trajectory_joints:
      64\n    state_timeout: 0.5\n    autostart: true\n    state_publish_rate: 0.0\n\
      \    thread_priority: 50\n    diagnostics_period: 1.0\n    command_topic: /effort_controller/commands\n\
      \    joint_states_topic: /joint_states\n"
    controller_params_file: 
      /tmp/rbfntsm-golden-mbc3kbf_/attempt1/paper_2dof_rbfntsmstw/rbfntsmstw/controller_params.yaml
    controller_params_source: topic /rbfntsm_controller/parameters
    duration: '2'
    golden: 'tests/data/regenerate.py: config/paper_2dof_stable.yaml, rbfntsmstw,
      2 s, lockstep'
    law: rbfntsmstw
    mode: lockstep
    package_version: 0.1.0
    plant_params: "plant_node:\n  ros__parameters:\n    robot: paper_2dof\n    joints:\n\
      \    - joint1\n    - joint2\n    initial_position:\n    - 0.0\n    - 0.0\n \
      \   initial_velocity: []\n    rate: 100.0\n    physics_substep: 0.001\n    integrator:
      euler\n    payload_mass_scale: 1.0\n    gravity_compensation: false\n    friction:\n\
      \      viscous: []\n      coulomb: []\n    disturbance:\n      constant: []\n\
      \      amplitude: []\n      frequency: 0.0\n      noise_std: []\n    noise:\n\
      \      position_std: 0.0\n      velocity_std: 0.0\n    seed: 0\n    command_timeout:
      0.5\n    exclusive_command: true\n    lockstep: true\n    publish_clock: true\n\
      \    thread_priority: 50\n    wait_for_subscribers: 2\n    lockstep_watchdog:
      1.0\n    stop_after: 2.0\n    start_time: 1.0\n"
    recorder: rbfntsm_controller/recorder_node
    recording_started: '2026-12-25T14:11:07.969843+00:00'
    storage: mcap
    timestamp_source: system
    use_sim_time: 'false'
  duration:
    nanoseconds: 10074446144
  files:
  - duration:
      nanoseconds: 10074446144
    message_count: 1019
    path: paper_2dof_rbfntsmstw.mcap
    starting_time:
      nanoseconds_since_epoch: 1798207868311229362
  message_count: 1019
  relative_file_paths:
  - paper_2dof_rbfntsmstw.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1798207868311229362
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 200
    topic_metadata:
      name: /joint_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 202
    topic_metadata:
      name: /effort_controller/commands
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
      type_description_hash: 
        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
  - message_count: 1
    topic_metadata:
      name: /rbfntsm_controller/joint_trajectory
      offered_qos_profiles: []
      serialization_format: cdr
      type: trajectory_msgs/msg/JointTrajectory
      type_description_hash: 
        RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e
  - message_count: 200
    topic_metadata:
      name: /rbfntsm_controller/controller_state
      offered_qos_profiles: []
      serialization_format: cdr
      type: control_msgs/msg/JointTrajectoryControllerState
      type_description_hash: 
        RIHS01_51d8dd89cc624cbe9daaeeb4d80d6de9b86168ffdc3be41fefc0953e3c26e480
  - message_count: 200
    topic_metadata:
      name: /rbfntsm_controller/law_state
      offered_qos_profiles: []
      serialization_format: cdr
      type: rbfntsm_msgs/msg/LawState
      type_description_hash: 
        RIHS01_0ceacc87a3ed1f91aa3c5234bf273054151998feb7946217eeed94ac6bd25912
  - message_count: 213
    topic_metadata:
      name: /clock
      offered_qos_profiles: []
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 1
    topic_metadata:
      name: /rbfntsm_controller/parameters
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  - message_count: 1
    topic_metadata:
      name: /rbfntsm_controller/trajectory_status
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rbfntsm_msgs/msg/TrajectoryStatus
      type_description_hash: 
        RIHS01_97dd09dee22eacc6070a10c54816d7abfcae8231a9c4144488df214d1ebefec5
  - message_count: 1
    topic_metadata:
      name: /plant_node/parameters
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  version: 9
