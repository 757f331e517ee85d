# Whole-body QP, the paper's profile (`bow-cloth run --controller paper`): eq. 10 with lambda_1 and lambda_2
# only (no arm-effort weight, no posture target) and eq. 11's joint-limit and self-collision rows only (no
# line-of-sight rows). Every other value as config/wholebody_qp.yaml. Units in brackets.
wholebody_qp:
  ros__parameters:
    urdf_path: ''                   # robot model; '' = /robot_description (the shipped bow.urdf until then)
    use_sim_time: true              # against the fake BOW; false on the real robot
    control_rate: 100.0             # [Hz] of the twists; the timer commands when they stop coming
    compute_on_twists: true         # solve when the twists arrive; the timer only when they are 2 periods old
    input_timeout: 0.1              # [s] older twists / joint_states / odom -> zero command
    cmd_vel_stamped: true           # TwistStamped (diff_drive_controller); false: Twist (wheelchair driver)
    weight_internal: 1.0            # lambda_1, null-space (internal) motion
    weight_base: 0.1                # lambda_2, base motion (the authors' demo value)
    weight_arm_effort: 0.0          # lambda_3: not in eq. 10
    weight_base_plan: 0.0           # no predictive layer in the paper
    posture_gain: 0.0               # [1/s] no posture target: lambda_1 penalises internal motion
    weight_gripper_orientation: 0.0 # eq. 7 an equality, as written
    base_max_linear_velocity: 1.0   # [m/s]
    base_max_angular_velocity: 1.0  # [rad/s]
    joint_margin: 0.05              # [rad] kept from every joint limit
    barrier_gain: 5.0               # [1/s] joint-limit barriers of eq. 11
    torso_clearance: 0.30           # [m] gripper x in the torso frame
    gripper_clearance: 0.10         # [m] between the grippers
    sight_clearance: 0.0            # [m] no line-of-sight rows
    person_keep_out: 0.0            # [m] not in eq. 11
    person_clearance: 0.0           # [m] not in eq. 11
    person_behind_hands: 0.35       # [m] the person's body axis behind their hands
    head_tracking: true             # the head (camera) turns towards the person's hands
    sight_timeout: 2.0              # [s] hands older than this are not kept in view
    sight_max_distance: 3.0         # [m] hands farther than this from the robot are rejected
    diagnostics_period: 1.0         # [s]
