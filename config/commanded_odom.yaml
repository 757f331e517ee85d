# /odom for the wheelchair, which reports none (bow_robot_bridge commanded_odom): the commanded
# (v, omega) integrated. Dead reckoning: see docs/real_robot.md for its drift.
commanded_odom:
  ros__parameters:
    use_sim_time: false         # the physical robot has no /clock
    rate: 100.0                 # [Hz] rate of /odom
    cmd_vel_stamped: false      # take /cmd_vel as TwistStamped
    command_timeout: 0.5        # [s] a command older than this counts as zero (the chair is assumed ...
    base_max_linear_velocity: 1.0  # [m/s] the chair's own |v| limit: a faster command is integrated at it
    base_max_angular_velocity: 1.0  # [rad/s] the chair's own |omega| limit
    initial_pose: [0.0, 0.0, 0.0]  # [m, m, rad] x, y, theta of base_link in odom at start
    diagnostics_period: 1.0     # [s] period of /diagnostics
