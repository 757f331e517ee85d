# Task controller, the paper's profile (`bow-cloth run --controller paper`): eqs. 5-7 as written -- no
# feed-forward, no give-up latch. Every other value as config/task_controller.yaml. Units in brackets.
task_controller:
  ros__parameters:
    urdf_path: ''                   # robot model; '' = /robot_description (the shipped bow.urdf until then)
    use_sim_time: true              # against the fake BOW; false on the real robot
    control_rate: 100.0             # [Hz] sim time
    input_timeout: 0.1              # [s] older joint_states / odom -> zero twists
    target_timeout: 0.3             # [s] older desired frame (stamped with its camera image) -> zero twists
    camera_status: 'kinect: Kinect bridge'  # its /diagnostics ERROR -> zero twists ('' = none)
    gain_orientation: 3.0           # [1/s] K_t, task frame orientation (eq. 5)
    gain_position: 3.0              # [1/s] K_t, task frame position
    gain_width: 3.0                 # [1/s] K_t, hand separation
    gain_keep_orientation: 2.0      # [1/s] K_E, gripper orientations (eq. 7)
    feed_forward: false             # eq. 5 as written: no velocity feed-forward
    feed_forward_window: 0.3        # [s] samples this recent estimate that velocity
    max_target_distance: 1.0        # [m] a desired frame farther than this from the grippers is rejected
    reject_hold: 0.5                # [s] zero output this long after a rejected desired frame
    give_up: false                  # the paper's controller never gives up
    give_up_position_error: 0.35    # [m] task-frame error above this for give_up_time -> stop (cannot follow)
    give_up_orientation_error: 45.0 # [deg] the same for orientation
    give_up_time: 1.0               # [s] sim time
    predict: false                  # the paper's controller has no predictive layer
    predict_rate: 10.0              # [Hz] plan solves
    predict_horizon: 2.0            # [s]
    predict_step: 0.2               # [s]
    predict_window: 1.0             # [s] desired frames this recent fit the person's constant twist
    predict_max_residual: 0.03      # [m] RMS miss of that twist above which nothing is predicted
    predict_keep_out: 0.8           # [m] base_link from the person's hands
    predict_hands_ahead: 0.3        # [m] the hands ahead of the desired frame (the pose table's distance)
    predict_max_linear: 0.8         # [m/s] the plan's |v|
    predict_max_angular: 0.8        # [rad/s] the plan's |omega|
    reach_file: ''                  # the arms' reach (boxes per edge yaw); '' = the shipped config/edge_reach.json
    max_linear_speed: 1.0           # [m/s] per gripper
    max_angular_speed: 2.0          # [rad/s] per gripper
    diagnostics_period: 1.0         # [s]
