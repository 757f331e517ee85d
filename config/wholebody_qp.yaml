# Whole-body QP (bow_cloth_control wholebody_qp): eqs. 8-11 with proxsuite. Units in brackets.
wholebody_qp:
  ros__parameters:
    urdf_path: ''                   # robot model; '' = /robot_description (the shipped bow.urdf until then)
    use_sim_time: true              # against the fake BOW; false on the real robot
    control_rate: 100.0             # [Hz] of the twists; the timer commands when they stop coming
    compute_on_twists: true         # solve when the twists arrive; the timer only when they are 2 periods old
    input_timeout: 0.1              # [s] older twists / joint_states / odom -> zero command
    cmd_vel_stamped: true           # TwistStamped (diff_drive_controller); false: Twist (wheelchair driver)
    weight_internal: 1.0            # lambda_1, null-space motion steered to the start posture
    weight_base: 0.1                # lambda_2, base motion (the authors' demo value)
    weight_arm_effort: 0.04         # lambda_3, arm joint speeds: the base leads on straight motion
    weight_base_plan: 0.1           # the base follows the predictive layer's plan while fresh; 0: ignored
    posture_gain: 1.0               # [1/s]
    weight_gripper_orientation: 0.03 # > 0: eq. 7 a cost of this weight; 0: an equality
    base_max_linear_velocity: 1.0   # [m/s]
    base_max_angular_velocity: 1.0  # [rad/s]
    joint_margin: 0.05              # [rad] kept from every joint limit
    barrier_gain: 5.0               # [1/s] joint-limit barriers of eq. 11
    torso_clearance: 0.30           # [m] gripper x in the torso frame
    gripper_clearance: 0.10         # [m] between the grippers
    sight_clearance: 0.10           # [m] arms clear of the camera's sight lines to the hands; 0: off
    person_keep_out: 1.1            # [m] base_link from the person's hands; 0: off
    person_clearance: 0.4           # [m] arms from the person's body axis; 0: off
    person_behind_hands: 0.35       # [m] the person's body axis behind their hands
    head_tracking: true             # the head (camera) turns towards the person's hands
    sight_timeout: 2.0              # [s] hands older than this are not kept in view
    sight_max_distance: 3.0         # [m] hands farther than this from the robot are rejected
    diagnostics_period: 1.0         # [s]
