# Panda demo trajectory (config/panda.yaml): all 7 arm joints move, rest to rest, in 4 s.
# Starts at the plant's initial_position (Franka's "ready" pose, example-robot-data's
# q0: elbow bent, away from every joint limit), goes to ready + d at 1.5 s, to
# ready - d/2 at 3 s and back at 4 s, with d = (0.5, 0.4, 0.5, 0.4, 0.6, 0.4, 0.6) rad:
# each joint sweeps 1.5 |d|, within its limits. Zero velocity and acceleration at
# every waypoint: quintic segments, peak speed 1.875 |d| rad/s (<= 1.125 rad/s,
# limits 2.175 and 2.61 rad/s).
# Format: rbfntsm_controller/trajectory_file.py (time_from_start relative to the start).
joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
              panda_joint5, panda_joint6, panda_joint7]
points:
  - time_from_start: 0.0
    positions:     [0.0, -0.7854, 0.0, -2.3562, 0.0, 1.5708, 0.7854]
    velocities:    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    accelerations: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - time_from_start: 1.5
    positions:     [0.5, -0.3854, 0.5, -1.9562, 0.6, 1.9708, 1.3854]
    velocities:    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    accelerations: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - time_from_start: 3.0
    positions:     [-0.25, -0.9854, -0.25, -2.5562, -0.3, 1.3708, 0.4854]
    velocities:    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    accelerations: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  - time_from_start: 4.0
    positions:     [0.0, -0.7854, 0.0, -2.3562, 0.0, 1.5708, 0.7854]
    velocities:    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    accelerations: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
