# Hand extraction (bow_cloth_perception hand_extraction). Units in brackets.
#   ros2 run bow_cloth_perception hand_extraction --ros-args --params-file config/hand_extraction.yaml
hand_extraction:
  ros__parameters:
    urdf_path: ''                   # robot model; '' = /robot_description (the shipped bow.urdf until then)
    use_sim_time: true                    # against the fake BOW; false on the real robot
    # gloves: OpenCV HSV (H 0..179, S and V 0..255); the fake BOW's green and purple gloves
    left_hsv_low: [45.0, 120.0, 40.0]
    left_hsv_high: [85.0, 255.0, 255.0]
    right_hsv_low: [135.0, 120.0, 40.0]
    right_hsv_high: [160.0, 255.0, 255.0]
    glove_radius: 0.045                   # [m] sphere fitted to the glove's visible surface
    min_pixels: 12                        # [px] smaller blobs are not a glove
    depth_min: 0.4                        # [m] valid depth range
    depth_max: 4.0                        # [m]
    sync_slop: 0.02                       # [s] colour/depth stamps must agree this well
    max_dropout: 0.5                      # [s] a hand unseen this long is lost
    pair_timeout: 3.0                     # [s] a hidden hand keeps its last seen offset from the other this long
    pair_turn_window: 1.0                 # [s] ... turned at the offset's yaw rate fitted over this much (0: fixed)
    gate: 0.3                             # [m] a detection this far from the prediction is an outlier
    measurement_noise: 0.005              # [m]
    accel_noise: 2.0                      # [m/s^2] constant-velocity model
    state_timeout: 0.5                    # [s] odom/joint_states must be this close to the image time
    diagnostics_period: 1.0               # [s]
