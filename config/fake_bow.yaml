# The fake Baxter-On-Wheels (bow_sim_bridge fake_bow). Units in brackets; every rate is rounded to a
# whole number of physics steps.
#   ros2 run bow_sim_bridge fake_bow --ros-args --params-file config/fake_bow.yaml
fake_bow:
  ros__parameters:
    urdf_path: ""                  # empty: the shipped config/bow.urdf
    physics_rate: 240.0            # [Hz] robot steps per sim second
    real_time_factor: 1.0          # sim s per wall s; 0 = as fast as possible (changeable at run time)
    paused: false                  # hold the simulation (changeable at run time)
    clock: sim                     # sim: stamps in sim time on /clock | wall: wall-clock stamps, no /clock
    lock_step: false               # wait for an arm command at each multiple of lock_step_period (sim clock)
    lock_step_period: 0.01         # [s] the whole-body QP's period
    lock_step_wait_wall: 1.0       # [s] wall time to wait for a command before running on without one
    lock_step_perception: true     # with lock_step, each frame waits for its desired hands (or no_[desired_]hands) too
    perception_wait_wall: 1.0      # [s] wall time to wait for that answer before running on without
    state_rate: 120.0              # [Hz] /joint_states and /odom
    camera_rate: 15.0              # [Hz] head RGB-D images; 0 = camera off
    camera_latency: 0.0667         # [s] exposure to publication: one camera period (16 physics steps) at most
    camera_width: 320              # [px]
    camera_height: 240             # [px]
    camera_fov_y: 60.0             # [deg] vertical field of view (Kinect v2 depth camera)
    depth_min: 0.4                 # [m] nearer: -inf (REP-118)
    depth_max: 4.5                 # [m] farther: +inf
    arm_command_timeout: 0.2       # [s] sim time without an arm command before the arms stop
    base_command_timeout: 0.5      # [s] sim time without /cmd_vel before the base stops
    command_watchdog_wall: 0.5     # [s] WALL time without a command before arms and base stop; 0 = off
    cmd_vel_stamped: true          # TwistStamped (diff_drive_controller); false: Twist (wheelchair driver)
    base_max_linear_velocity: 1.0  # [m/s]
    base_max_angular_velocity: 1.0 # [rad/s]
    # carry pose: gripper tips 0.4 m apart, 0.805 m ahead of base_link, 0.845 m above the floor
    # (elbows out and low, below the camera's sight lines; see CARRY_LEFT in fake_bow_node.py)
    initial_arm_positions: [0.1943, -0.2151, -1.9629, 2.418, 2.3502, 1.5346, -1.4635,     # left s0..w2 [rad]
                            -0.1943, -0.2151, 1.9629, 2.418, -2.3502, 1.5346, 1.4635]     # right s0..w2 [rad]
    initial_base_pose: [0.0, 0.0, 0.0]   # x [m], y [m], theta [rad] of base_link in odom
    head_pan: 0.0                  # [rad]
    diagnostics_period: 1.0        # [s]
    camera_process: true           # render in a process of its own (false: on the physics thread)
    camera_process_nice: 5         # its niceness: it yields the cores to the physics and the controllers
    # the sheet (0.6 x 0.4 m, 31 x 31 nodes, 0.5 kg, the authors' solver settings) and the person
    cloth: true
    cloth_rate: 120.0              # [Hz] sheet steps (the authors' 1/120 s); physics_rate / a whole number
    cloth_structural_stiffness: 0.1  # kLST of structural and diagonal links, (0, 1] (the authors')
    cloth_bending_stiffness: 0.1   # kLST of bending links (nodes two links apart), (0, 1]
    cloth_damping: 0.1             # kDP, share of the velocity removed each step, [0, 1]
    cloth_iterations: 5            # position iterations per sheet step
    cloth_mesh: authors            # authors (one alternating diagonal per quad) | both_diagonals
    cloth_mass: 0.5                # [kg]
    grasp_radius: 0.04             # [m] patch of nodes held with each corner
    held_edge: short               # the person and the robot each hold a 0.4 m edge; "long": 0.6 m
    person_path: ""                # backwards_turn | forward_park | rotate_in_place | file.yaml | "" (stand)
    person_start_delay: 2.0        # [s] the sheet settles before the person walks
    glove_left_rgb: [0.1, 0.75, 0.2]   # green
    glove_right_rgb: [0.7, 0.1, 0.8]   # purple
    strain_rate: 60.0              # [Hz] /cloth/strain and the ground truth of the person
    cloth_points_rate: 15.0        # [Hz] /cloth/points
    markers_rate: 2.0              # [Hz] /cloth/markers
    wait_for_nodes: ""              # comma-separated node names that must be up (answer parameters) first
    # sensor faults (simulation only; bow-cloth run --fault sets them): none by default
    fault_start: 0.0                # [s] sim time
    fault_duration: 0.0             # [s] 0: no fault
    fault_freeze: ""                # topics not published during the fault
    fault_camera_drop: 0.0          # fraction of camera frames dropped
    fault_state_delay: 0.0          # [s] joint_states/odom published this late
