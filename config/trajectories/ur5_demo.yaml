# UR5 demo trajectory (config/ur5.yaml): every joint moves, rest to rest, in 4 s.
# Starts at the plant's initial_position (UR "home": upper arm up, forearm and
# wrist bent, no singular joint), goes to home + d at 1.5 s, to home - d/2 at 3 s
# and back home at 4 s, with d = (0.6, 0.4, -0.5, 0.6, 0.6, 0.8) rad: each joint
# sweeps 1.5 |d|. Zero velocity and acceleration at every waypoint: quintic
# segments, peak speed 1.875 |d| rad/s (<= 1.5 rad/s, limits 3.15 and 3.2 rad/s).
# Format: rbfntsm_controller/trajectory_file.py (time_from_start relative to the start).
joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint,
              wrist_1_joint, wrist_2_joint, wrist_3_joint]
points:
  - time_from_start: 0.0
    positions:     [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
    velocities:    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    accelerations: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - time_from_start: 1.5
    positions:     [0.6, -1.1708, 1.0708, -0.9708, -0.9708, 0.8]
    velocities:    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    accelerations: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - time_from_start: 3.0
    positions:     [-0.3, -1.7708, 1.8208, -1.8708, -1.8708, -0.4]
    velocities:    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    accelerations: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - time_from_start: 4.0
    positions:     [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
    velocities:    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    accelerations: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
