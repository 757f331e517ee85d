# Baxter's arms and head on the physical BOW (bow_robot_bridge arms): the lab's Robot Raconteur hosts as
# /joint_states and the arm and head commands. docs/real_robot.md says how to start the hosts.
baxter_arms:
  ros__parameters:
    use_sim_time: false         # the physical robot has no /clock
    baxter_url: "tcp://localhost:1111/BaxterJointServer/Baxter"  # the lab's joint host
    peripherals_url: "tcp://localhost:2222/BaxterPeripheralServer/BaxterPeripherals"  # the head
    rate: 100.0                 # [Hz] rate of /joint_states and of the arm commands sent (the host's own ...
    command_timeout: 0.2        # [s] the arms get zero when no valid command is newer than this
    state_max_age: 0.1          # [s] a joint state that took longer than this to read is not published ...
    request_timeout: 0.5        # [s] a call a host does not answer within this fails (the link is then ...
    reconnect_min: 0.5          # [s] first wait before reconnecting to a lost host
    reconnect_max: 5.0          # [s] longest wait between reconnection attempts
    velocity_limit_scale: 1.0   # commands above this share of the URDF's joint velocity limits are ...
    urdf_path: ""               # URDF with the joint limits
    diagnostics_period: 1.0     # [s] period of /diagnostics
